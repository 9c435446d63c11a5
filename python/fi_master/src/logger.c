/* The FMI 2.0 logger callback (fmi2CallbackLogger is variadic: a printf-style message
 * with its arguments). Stable Rust cannot define a variadic function, so this C shim
 * formats the message and hands the finished text to fi_master_log_sink (src/lib.rs). */
#include <stdarg.h>
#include <stdio.h>

extern void fi_master_log_sink(void *env, const char *instance, int status, const char *category, const char *text);

void fi_master_logger(void *env, const char *instance, int status, const char *category, const char *message, ...) {
    char text[4096];
    va_list ap;
    va_start(ap, message);
    if (message)
        vsnprintf(text, sizeof text, message, ap);
    else
        text[0] = '\0';
    va_end(ap);
    fi_master_log_sink(env, instance, status, category, text);
}
