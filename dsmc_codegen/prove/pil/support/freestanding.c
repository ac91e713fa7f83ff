/* memcpy/memset that gcc may emit calls to even with -ffreestanding. */
#include <stddef.h>
__attribute__((weak)) void *memcpy(void *d, const void *s, size_t n)
{
    unsigned char *dd = d; const unsigned char *ss = s;
    while (n--) *dd++ = *ss++;
    return d;
}
__attribute__((weak)) void *memset(void *d, int c, size_t n)
{
    unsigned char *dd = d;
    while (n--) *dd++ = (unsigned char)c;
    return d;
}
