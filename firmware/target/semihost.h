/* semihost.h - the two ARM semihosting calls the target test needs (QEMU -semihosting). */
#ifndef SEMIHOST_H
#define SEMIHOST_H

void semihost_write0(const char *s);
__attribute__((noreturn)) void semihost_exit(int code);

#endif
