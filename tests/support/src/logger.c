/* The importer side of FMI 2.0 logging for tests: a variadic logger that formats the message
 * as an importer would and hands it to a Rust sink. */
#include <stdarg.h>
#include <stdio.h>

extern void lario_test_log_sink(void *env, const char *instance, int status, const char *category,
                                const char *message);

void lario_test_logger(void *env, const char *instance, int status, const char *category,
                       const char *message, ...) {
    char buffer[16384];
    va_list args;
    va_start(args, message);
    vsnprintf(buffer, sizeof buffer, message, args);
    va_end(args);
    lario_test_log_sink(env, instance, status, category, buffer);
}
