/*
 * Test-only stand-in for bcryptprimitives.dll, never shipped: Rust's standard library on
 * Windows 10 and later draws its random seeds from ProcessPrng in that DLL, which Wine 8.0
 * does not provide, so lario's DLL would not load under it. Placed beside the test driver,
 * this DLL provides ProcessPrng through RtlGenRandom (advapi32's SystemFunction036), which
 * Wine has. On Windows itself the system's DLL is used and this file plays no part.
 */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x10000000 ? 0x10000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
