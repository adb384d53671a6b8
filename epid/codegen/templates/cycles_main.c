/* cycles_main.c: the instruction-count harness of `epid export-c --check` (instructions).
 * Feeds ${prefix}_ctrl_step a sensor sequence held in constant arrays (no file or stdio, so
 * that the same source runs on the host under valgrind's callgrind and on qemu's mps2-an386
 * Cortex-M4F), one call a step; the counts are taken per call by the tool, from the entry
 * of ${prefix}_ctrl_step to its return.
 *
 * OP 0 is ${prefix}_ctrl_init(ADC), OP 1 is ${prefix}_ctrl_step(ADC, REF) with the float32
 * reference given by its IEEE-754 bits. Written by the check (epid ${version}); not part of
 * the export.
 */
#include <stdint.h>

#include "${prefix}_ctrl.h"

#define N_OPS ${n_ops}

static const uint8_t OP[N_OPS] = {
    ${op}};
static const uint16_t ADC[N_OPS] = {
    ${adc}};
static const uint32_t REF[N_OPS] = {
    ${ref}};

static ${prefix}_ctrl_state state; /* zeroed: FAULT_NOT_INIT until the first init */
volatile uint32_t cycles_sink;     /* the outputs go here, so that no call is optimised away */

int main(void)
{
    long i;
    for (i = 0; i < N_OPS; i++) {
        if (OP[i] == 0u) {
            ${prefix}_ctrl_init(&state, ADC[i]);
        } else {
            union {
                uint32_t bits;
                float value;
            } ref;
            uint16_t dac_a, dac_b;
            uint8_t faults;
            ref.bits = REF[i];
            faults = ${prefix}_ctrl_step(&state, ADC[i], ref.value, &dac_a, &dac_b);
            cycles_sink += (uint32_t)faults + (uint32_t)dac_a + (uint32_t)dac_b;
        }
    }
    return 0;
}
