/*
 * TEST-ONLY stand-in for Windows' bcryptprimitives.dll, which wine 8.0 lacks: Rust's std
 * imports its ProcessPrng (Windows 10 and later have the real one). It fills the buffer
 * from advapi32's SystemFunction036 (RtlGenRandom). tests/python/test_cross_platform.py
 * builds it with mingw-w64 next to the test master under wine; it is never shipped in an
 * FMU (the test asserts that no FMU contains it).
 */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    while (length > 0) {
        ULONG chunk = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk))
            return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
