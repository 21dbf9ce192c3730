/*
 * A PD(+I) controller for dpmc in C: the built-in control law of dpmc's reference engine
 * (docs/controller.md), which it equals bit for bit (tests/controller.rs). Build:
 *
 *     cc -O2 -ffp-contract=off -shared -fPIC -I include -o libpd_controller.so examples/controllers/pd.c
 *
 * (-ffp-contract=off: no fused multiply-adds, which would round differently from dpmc's.)
 *
 * It takes the gain set from the setup; an optional parameter or config line `p_scale = x`
 * multiplies the proportional gains (a knob to sweep).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dpmc_controller.h"

typedef struct {
    double p[3], d[3], i[3];
    double bound[3];    /* anti-windup bound on the integral state (the limit over I) */
    double integral[3]; /* the error's time integral (m s, m s, rad s) */
    double dt;
} pd_state;

static double clamp(double x, double lo, double hi) {
    if (x < lo) x = lo;
    if (x > hi) x = hi;
    return x;
}

/* `p_scale = x` on a line of the config text; 1 when absent. */
static int config_p_scale(const char *config, double *p_scale, char *error, size_t error_len) {
    const char *at = strstr(config, "p_scale");
    if (!at) return 0;
    at = strchr(at, '=');
    char *end = NULL;
    double v = at ? strtod(at + 1, &end) : 0.0;
    if (!at || end == at + 1 || !(v > 0.0)) {
        snprintf(error, error_len, "config: `p_scale = <a positive number>` expected");
        return -1;
    }
    *p_scale = v;
    return 0;
}

uint32_t dpmc_controller_abi_version(void) { return DPMC_CONTROLLER_ABI_VERSION; }

void *dpmc_controller_create(const dpmc_controller_setup *s, char *error, size_t error_len) {
    double p_scale = 1.0;
    if (config_p_scale(s->config, &p_scale, error, error_len) != 0) return NULL;
    for (uint32_t k = 0; k < s->n_parameters; k++) {
        if (strcmp(s->parameter_names[k], "p_scale") == 0) {
            p_scale = s->parameter_values[k];
        } else {
            snprintf(error, error_len, "unknown parameter `%s` (this controller takes p_scale)", s->parameter_names[k]);
            return NULL;
        }
    }
    pd_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(error, error_len, "out of memory");
        return NULL;
    }
    st->dt = s->dt_s;
    for (int k = 0; k < 3; k++) {
        st->p[k] = s->p[k] * p_scale;
        st->d[k] = s->d[k];
        st->i[k] = s->i[k];
        st->bound[k] = s->i[k] > 0.0 ? s->integral_limit[k] / s->i[k] : 0.0;
        /* Integral action starts holding the expected mean load. */
        st->integral[k] = s->i[k] > 0.0 ? clamp(-s->steady_load[k] / s->i[k], -st->bound[k], st->bound[k]) : 0.0;
    }
    return st;
}

int32_t dpmc_controller_step(void *state, const dpmc_controller_input *in, dpmc_controller_output *out) {
    pd_state *st = state;
    for (int k = 0; k < 3; k++) {
        if (st->i[k] > 0.0) {
            st->integral[k] = clamp(st->integral[k] + in->error_body[k] * st->dt, -st->bound[k], st->bound[k]);
        }
        out->tau[k] = st->p[k] * in->error_body[k] - st->d[k] * in->velocity_body[k] + st->i[k] * st->integral[k]
                      - in->wind_load[k];
    }
    return 0;
}

void dpmc_controller_destroy(void *state) { free(state); }
