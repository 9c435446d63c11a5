"""Point 6 of issue 24: a sweep against a TLS cluster. A `dask scheduler` and two `dask
worker` processes on 127.0.0.1 with certificates made here for the test (a CA of the test
signs the scheduler's, the workers' and the client's certificates; require_encryption),
the sweep through the command line with --scheduler tls://... and the client's
certificate, equal bit for bit to the one-by-one runs; and clients that are refused: one
without TLS settings, a TLS handshake with the CA but no certificate of its own, one whose certificate
another CA signed, and a plain tcp:// connection to the TLS port."""

import datetime
import ipaddress
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))
from fi_sweep.spec import load_spec  # noqa: E402
from fi_sweep.sweep import run_serial  # noqa: E402


def make_ca(directory, name):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
            .sign(key, hashes.SHA256()))
    path = directory / f"{name}.pem"
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return {"key": key, "cert": cert, "path": str(path)}


def make_cert(directory, ca, name):
    """A certificate for 127.0.0.1 / localhost signed by `ca` (for servers and clients)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca["cert"].subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                        x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                           critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(ca["key"], hashes.SHA256()))
    cpath, kpath = directory / f"{name}.pem", directory / f"{name}.key"
    cpath.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    kpath.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                        serialization.NoEncryption()))
    os.chmod(kpath, 0o600)
    return str(cpath), str(kpath)


@pytest.fixture
def tls_cluster(tmp_path):
    certs = tmp_path / "certs"
    certs.mkdir()
    ca = make_ca(certs, "test-ca")
    node = make_cert(certs, ca, "node")
    client = make_cert(certs, ca, "client")
    rogue_ca = make_ca(certs, "rogue-ca")
    rogue = make_cert(certs, rogue_ca, "rogue")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION"] = "True"
    env["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"
    tls = ["--tls-ca-file", ca["path"], "--tls-cert", node[0], "--tls-key", node[1]]
    procs = []

    def start(args, cwd):
        cwd.mkdir(parents=True, exist_ok=True)
        log = open(cwd / "log.txt", "w")
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=cwd, env=env,
                             stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(p)
        return p

    try:
        sched_file = tmp_path / "scheduler" / "scheduler.json"
        start(["scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(sched_file), *tls], tmp_path / "scheduler")
        end = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            if time.monotonic() > end or procs[0].poll() is not None:
                pytest.fail("dask scheduler (TLS) did not start: " + (tmp_path / "scheduler" / "log.txt").read_text())
            time.sleep(0.1)
        time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tls://127.0.0.1:"), address
        for i in range(2):
            start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", f"w{i}",
                   "--local-directory", str(tmp_path / f"w{i}"), *tls], tmp_path / f"w{i}")
        from distributed import Client
        from distributed.security import Security

        sec = Security(tls_ca_file=ca["path"], tls_client_cert=client[0], tls_client_key=client[1],
                       require_encryption=True)
        with Client(address, security=sec, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield {"address": address, "ca": ca["path"], "client": client, "rogue": rogue,
               "rogue_ca": rogue_ca["path"], "security": sec}
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def test_sweep_on_a_tls_cluster_and_clients_without_its_certificates_are_refused(tls_cluster, fmu_path, tmp_path):
    spec = {"fmu": fmu_path,
            "design": {"method": "monte_carlo", "n": 6, "seed": 5,
                       "parameters": {"k1": {"rel": 0.05}, "alpha1": {"delta": 0.02}}},
            "inputs": [{"name": "step", "type": "steplike", "amplitude": 1e-3, "tc": 2e-3}],
            "simulation": {"stop_time": 0.01, "step": 1e-5},
            "metrics": {"peak": ["F1", "F2"], "rms": ["F2"]}}
    path = tmp_path / "tls.json"
    path.write_text(json.dumps(spec))
    addr, (cert, key) = tls_cluster["address"], tls_cluster["client"]
    r = subprocess.run([str(REPO / "scripts" / "sweep"), str(path), "--out", str(tmp_path / "o"),
                        "--scheduler", addr, "--tls-ca-file", tls_cluster["ca"], "--tls-cert", cert,
                        "--tls-key", key, "--no-progress", "--no-plot"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "6 runs (0 already done, 6 run now, on 2 workers), 0 failed" in r.stdout, r.stdout
    run_serial(load_spec(path), tmp_path / "serial")
    drop = ["wall_s", "cpu_s", "worker"]
    got = pq.read_table(tmp_path / "o" / "results.parquet").drop_columns(drop)
    assert got.equals(pq.read_table(tmp_path / "serial" / "results.parquet").drop_columns(drop))

    # refused: the same command without the client's certificate (Dask's default settings:
    # no TLS) fails to connect, and so do clients with the CA but no certificate of their
    # own, with a certificate of another CA, and a plain tcp:// client at the TLS port
    bad = subprocess.run([str(REPO / "scripts" / "sweep"), str(path), "--out", str(tmp_path / "o2"),
                          "--scheduler", addr, "--no-progress", "--no-plot"],
                         capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="5s"))
    assert bad.returncode == 2 and "needs the cluster's CA and this client's certificate" in bad.stderr, \
        bad.stdout + bad.stderr
    from distributed import Client
    from distributed.security import Security

    refused = {
        "certificate of another CA": Security(tls_ca_file=tls_cluster["ca"], tls_client_cert=tls_cluster["rogue"][0],
                                              tls_client_key=tls_cluster["rogue"][1], require_encryption=True),
        "another CA's view of the scheduler": Security(tls_ca_file=tls_cluster["rogue_ca"], tls_client_cert=cert,
                                                       tls_client_key=key, require_encryption=True),
    }
    for what, sec in refused.items():
        with pytest.raises((OSError, TimeoutError)):
            Client(addr, security=sec, timeout="5s")
            pytest.fail(f"a client with {what} was let in")
    with pytest.raises((OSError, TimeoutError, TypeError, ValueError)):
        Client(addr.replace("tls://", "tcp://"), timeout="5s")
    # the scheduler requires a client certificate: a TLS handshake that trusts the CA but
    # shows none is cut off by the scheduler (Dask's Security cannot even be asked for it)
    import socket
    import ssl

    host, port = addr[len("tls://"):].rsplit(":", 1)
    ctx = ssl.create_default_context(cafile=tls_cluster["ca"])
    with pytest.raises((ssl.SSLError, ConnectionError)):
        with socket.create_connection((host, int(port)), timeout=5) as raw, \
                ctx.wrap_socket(raw, server_hostname="127.0.0.1") as tls:
            tls.sendall(b"\0" * 64)  # (TLS 1.3: the refusal arrives at the first read)
            if not tls.recv(1):
                raise ConnectionError("closed by the scheduler")
    # while the right certificate still gets in
    with Client(addr, security=tls_cluster["security"], timeout="30s") as c:
        assert len(c.nthreads()) == 2
