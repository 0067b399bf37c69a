/* TEST-ONLY stand-in for Windows' bcryptprimitives.dll, which wine 8.0 lacks.
 *
 * Rust's std on Windows 10 and later takes its random bytes (HashMap seeds) from
 * ProcessPrng in bcryptprimitives.dll; every real Windows 10 and 11 has that DLL.
 * Under wine 8.0 the import cannot be resolved and no Rust DLL or EXE loads. This
 * file provides ProcessPrng over advapi32's RtlGenRandom (SystemFunction036), for the
 * tests that run the Windows binaries under wine. It is built into the tests' own
 * folder only (tests/cross/wine-run) and is never packaged into an FMU or a dist
 * folder (tests/python/test_platforms.py checks that no FMU contains it). */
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
