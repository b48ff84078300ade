/*
 * What the two C drivers (fmu_driver.c for FMI 2.0, fmu3_driver.c for FMI 3.0) share: loading
 * the library and its functions on Linux (dlopen) and Windows (LoadLibrary), and leaving with
 * a message when a function is missing. DRIVER_NAME, defined before the include, prefixes the
 * messages.
 */
#ifndef LARIO_DRIVER_COMMON_H
#define LARIO_DRIVER_COMMON_H

#include <stdio.h>
#include <stdlib.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library_t;
static library_t open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library_t lib, const char *name) { return (void *)GetProcAddress(lib, name); }
#else
#include <dlfcn.h>
typedef void *library_t;
static library_t open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library_t lib, const char *name) { return dlsym(lib, name); }
#endif

static void *need(library_t lib, const char *name) {
    void *f = symbol(lib, name);
    if (!f) {
        fprintf(stderr, DRIVER_NAME ": the library does not export %s\n", name);
        exit(2);
    }
    return f;
}

#endif
