/* Test-only stand-in for bcryptprimitives.dll under Wine 8 (never part of the FMU).
 *
 * Rust's std (>= 1.78) on Windows draws its random seeds (HashMap's RandomState) from
 * bcryptprimitives.dll!ProcessPrng, which every Windows 10 and later has. Wine 8.0 (Debian 12)
 * has a bcryptprimitives.dll without ProcessPrng, so the FMU's DLL would not load there.
 * tests/python/test_platforms.py builds this DLL with mingw, puts it next to the C master
 * (the application directory, searched first) and runs Wine with
 * WINEDLLOVERRIDES=bcryptprimitives=n. It answers from RtlGenRandom (advapi32
 * SystemFunction036), as Wine's own bcrypt does. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length); /* RtlGenRandom */

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x10000000 ? 0x10000000 : (ULONG)len;
        if (!SystemFunction036(data, n)) return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
