/* Empty function with P_step's signature, used to calibrate the call cost. */
#include <stdint.h>
#include "pil_cfg_types.h"

PIL_U_T pil_empty(PIL_STATE_T *st, PIL_X_T a, PIL_X_T b)
{
    (void)st; (void)a; (void)b;
    return (PIL_U_T)0;
}
