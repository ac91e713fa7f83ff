/* dsmc_runtime.h -- part of the dsmc-codegen runtime; do not edit (regenerate instead).
 * SPDX-License-Identifier: MIT (dsmc-codegen's licence)
 *
 * Common definitions shared by every generated controller, whatever its prefix or
 * number format.
 */
#ifndef DSMC_RUNTIME_H
#define DSMC_RUNTIME_H

#include <stdint.h>

/* Bumped whenever the generated code and the runtime stop fitting each other.
 * Every generated .c checks it, so a stale runtime header fails at compile time.
 * 2: the fields of every generated state struct are ordered by size, largest first.
 * 3: a state whose fields would leave 2 bytes of tail padding on a 32-bit core ends in
 *    uint16_t tag (P_STATE_TAG, written by P_init): one size and no padding on every target.
 * 4: the tail tags (uint8_t tag8, uint16_t tag, uint32_t tag32, smallest first, each where
 *    needed) fill every state to a multiple of its largest field's size: q31, int64 and
 *    int8 states too are one size with no padding on every target. */
#define DSMC_RUNTIME_ABI 4

/* C99 has no static_assert; a negative array size fails the build instead. */
#define DSMC_STATIC_ASSERT(cond, name) typedef char dsmc_static_assert_##name[(cond) ? 1 : -1]

#endif /* DSMC_RUNTIME_H */
