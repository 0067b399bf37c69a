/* Test-only stand-in for Windows' bcryptprimitives.dll, which wine 8.0 lacks: Rust's
 * std (1.78 and later) imports ProcessPrng from it. This one fills the buffer with
 * advapi32's RtlGenRandom (SystemFunction036). Built by tests/cross/build for the
 * wine runs only; never shipped (a real Windows 10/11 has the DLL). */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len)
{
    while (len > 0) {
        ULONG n = len > 0x10000000 ? 0x10000000 : (ULONG)len;
        if (!SystemFunction036(data, n))
            return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
