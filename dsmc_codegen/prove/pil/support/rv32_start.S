/* Minimal RV32 startup for QEMU virt (-bios none, entry 0x80000000). */
    .section .text.start, "ax"
    .globl _start
_start:
    .option push
    .option norelax
    .option arch, +zicsr
    la   sp, _estack
    la   t0, pil_trap
    csrw mtvec, t0
    .option pop
    la   t0, _sbss
    la   t1, _ebss
1:  bgeu t0, t1, 2f
    sw   zero, 0(t0)
    addi t0, t0, 4
    j    1b
2:  call main
    li   t0, 0x100000
    li   t1, 0x5555
    sw   t1, 0(t0)
3:  j    3b

    .align 2
pil_trap:                       /* any trap: exit with code 3 */
    li   t0, 0x100000
    li   t1, 0x33333
    sw   t1, 0(t0)
4:  j    4b
