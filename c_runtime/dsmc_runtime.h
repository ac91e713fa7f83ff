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
 * 2: the fields of every generated state struct are ordered by size, largest first. */
#define DSMC_RUNTIME_ABI 2

/* C99 has no static_assert; a negative array size fails the build instead. */
#define DSMC_STATIC_ASSERT(cond, name) typedef char dsmc_static_assert_##name[(cond) ? 1 : -1]

#endif /* DSMC_RUNTIME_H */
