; switch.S: the context switch of the Betty kernel on the ATmega128 (avr-gcc, avr5).
;
; The saved context of a task, from its stack top down (36 bytes):
;   PC low, PC high   (pushed by the interrupt, or by the call to kernel_port_yield)
;   r0, SREG, r1, r2 ... r31, RAMPZ
; and SP, pointing below RAMPZ, is stored in the TCB of the task (kernel_task_t.sp, offset 0).
; The next task is kernel_current->next (offset 2): round robin over a ring, one load.
;
; Cycle count of a tick switch, ISR entry to the first instruction of the next task:
;   interrupt response 4 + jmp in the vector table 3                    =   7
;   save: push r0, in, push, push r1, clr r1, 30 x push, in, push        =  71
;   SP -> TCB: lds, lds, in, st, in, st                                  =  10
;   pick: ld, ld, sts, sts                                               =   8
;   TCB -> SP: ld, out, ldd, out                                         =   6
;   restore: pop, out, 30 x pop, pop r1, pop, out, pop, reti             =  74
;                                                                  total = 176
#include <avr/io.h>

#define TCB_SP 0
#define TCB_NEXT 2

        .extern kernel_current

; ---------------------------------------------------------------------------------------
        .macro SAVE_REST
        push    r1
        clr     r1                      ; r1 is the zero register of the C ABI
        push    r2
        push    r3
        push    r4
        push    r5
        push    r6
        push    r7
        push    r8
        push    r9
        push    r10
        push    r11
        push    r12
        push    r13
        push    r14
        push    r15
        push    r16
        push    r17
        push    r18
        push    r19
        push    r20
        push    r21
        push    r22
        push    r23
        push    r24
        push    r25
        push    r26
        push    r27
        push    r28
        push    r29
        push    r30
        push    r31
        in      r0, _SFR_IO_ADDR(RAMPZ)
        push    r0
        ; SP into the TCB of the running task
        lds     r26, kernel_current
        lds     r27, kernel_current+1
        in      r0, _SFR_IO_ADDR(SPL)
        st      X+, r0
        in      r0, _SFR_IO_ADDR(SPH)
        st      X+, r0
        ; pick: kernel_current = kernel_current->next (X points at .next)
        ld      r28, X+
        ld      r29, X
        sts     kernel_current, r28
        sts     kernel_current+1, r29
        .endm

; ---------------------------------------------------------------------------------------
; Timer1 compare A: the tick. Pre-empts the running task and switches to the next.
        .section .text.kernel_switch,"ax",@progbits
        .global TIMER1_COMPA_vect
        .type   TIMER1_COMPA_vect, @function
TIMER1_COMPA_vect:
        push    r0
        in      r0, _SFR_IO_ADDR(SREG)
        push    r0
        SAVE_REST
        ; fall through into the restore of the task now in Y
kernel_restore_y:
        ld      r0, Y                   ; SP from the TCB of the new task (I is clear here)
        out     _SFR_IO_ADDR(SPL), r0
        ldd     r0, Y+1
        out     _SFR_IO_ADDR(SPH), r0
kernel_restore_sp:
        pop     r0
        out     _SFR_IO_ADDR(RAMPZ), r0
        pop     r31
        pop     r30
        pop     r29
        pop     r28
        pop     r27
        pop     r26
        pop     r25
        pop     r24
        pop     r23
        pop     r22
        pop     r21
        pop     r20
        pop     r19
        pop     r18
        pop     r17
        pop     r16
        pop     r15
        pop     r14
        pop     r13
        pop     r12
        pop     r11
        pop     r10
        pop     r9
        pop     r8
        pop     r7
        pop     r6
        pop     r5
        pop     r4
        pop     r3
        pop     r2
        pop     r1
        pop     r0
        out     _SFR_IO_ADDR(SREG), r0
        pop     r0
        reti
        .size   TIMER1_COMPA_vect, .-TIMER1_COMPA_vect

; ---------------------------------------------------------------------------------------
; void kernel_port_yield(void): the same frame as an interrupt (the call pushed the
; return address), so the task resumes with the same restore path and reti.
; Called with interrupts enabled; the saved SREG keeps I set.
        .global kernel_port_yield
        .type   kernel_port_yield, @function
kernel_port_yield:
        push    r0
        in      r0, _SFR_IO_ADDR(SREG)
        cli
        push    r0
        SAVE_REST
        rjmp    kernel_restore_y
        .size   kernel_port_yield, .-kernel_port_yield

; ---------------------------------------------------------------------------------------
; void kernel_port_start(void): load the SP of the first task and restore it. Never returns.
        .global kernel_port_start
        .type   kernel_port_start, @function
kernel_port_start:
        cli
        lds     r28, kernel_current
        lds     r29, kernel_current+1
        rjmp    kernel_restore_y
        .size   kernel_port_start, .-kernel_port_start
