/*
 * dpmc_controller.h: the C ABI of a user's DP controller for dpmc (docs/controller.md).
 *
 * A controller is a shared library exporting the four functions below. dpmc loads it when a
 * campaign says  [dp] controller = { library = "...", config = "..." }  and calls it on the CPU
 * reference engine, once per time step of every realisation. dpmc keeps its own observer,
 * allocation and thruster model; the controller replaces the built-in PD(+I) control law and
 * may instead command the thrusters itself.
 *
 * Units: SI at the campaign's scale (a 1:40 model-scale campaign gives model-scale metres,
 * newtons and seconds). Angles in radians. Frames: earth (x north, y east, heading clockwise
 * from north) where a field says so, otherwise body axes (x forward, y to starboard, yaw
 * clockwise seen from above), about the centre of gravity.
 *
 * Timing: at step k (t = k dt) dpmc senses the position, delays it by the campaign's
 * control_delay, updates its observer, calls dpmc_controller_step, allocates the demand and steps
 * the thrusters, which deliver during the same step. The observer then predicts with the demand.
 *
 * A controller must not allocate memory in dpmc_controller_step, must not keep global or static
 * state (realisations run on several threads at once, each with its own state from
 * dpmc_controller_create, and results must not depend on their order), and must be deterministic.
 */
#ifndef DPMC_CONTROLLER_H
#define DPMC_CONTROLLER_H

#include <stddef.h>
#include <stdint.h>

#define DPMC_CONTROLLER_ABI_VERSION 1u
#define DPMC_MAX_THRUSTERS 8

/* What a realisation's controller starts with (dpmc_controller_create). */
typedef struct dpmc_controller_setup {
    uint32_t abi_version;           /* DPMC_CONTROLLER_ABI_VERSION */
    uint32_t n_thrusters;
    double dt_s;                    /* time step (s): one call a step */
    double p[3], d[3], i[3];        /* the case's gain set: surge, sway (N/m, N s/m, N/(m s)), yaw (per rad) */
    double integral_limit[3];       /* the built-in's anti-windup bound on |I integral(e)| (N, N, N m) */
    double steady_load[3];          /* mean environmental load expected at the start (N, N, N m, body) */
    double thruster_x[DPMC_MAX_THRUSTERS]; /* thruster positions from the CG (m, body) */
    double thruster_y[DPMC_MAX_THRUSTERS];
    double max_thrust[DPMC_MAX_THRUSTERS]; /* N */
    uint32_t n_parameters;          /* the gain set's [gains.<name>.controller] table */
    uint32_t reserved;
    const char *const *parameter_names;
    const double *parameter_values;
    const char *config;             /* the text of dp.controller.config ("" without one) */
    const char *config_path;        /* its path ("" without one) */
} dpmc_controller_setup;

/* What the controller sees at a step. */
typedef struct dpmc_controller_input {
    double time_s;                  /* from the realisation's start, warm-up included */
    double measured[3];             /* measured position of the measurement point, LF + WF, earth (m, m, rad) */
    double estimate[3];             /* dpmc's observer: LF position estimate, earth (m, m, rad) */
    double estimate_rate[3];        /* its rates, earth (m/s, m/s, rad/s) */
    double error_body[3];           /* set point (the origin) less the estimate, body axes of the estimated heading */
    double velocity_body[3];        /* estimated velocity, body axes of the estimated heading */
    double wind_load[3];            /* wind load to cancel (N, N, N m, body); zero unless [dp] wind_feedforward */
    double azimuth[DPMC_MAX_THRUSTERS]; /* present azimuths (rad, body; 0 = thrust forward) */
    uint32_t lost_thrusters;        /* bit i: thruster i is known lost (after the failure's detection delay) */
    uint32_t n_thrusters;
} dpmc_controller_input;

/* What the controller returns at a step (dpmc zeroes it before each call). */
typedef struct dpmc_controller_output {
    double tau[3];                  /* force and moment demand (N, N, N m, body), allocated by dpmc */
    uint32_t thruster_commands;     /* 1: use thrust[] and azimuth[] below instead of allocating tau */
    uint32_t reserved;
    double thrust[DPMC_MAX_THRUSTERS];  /* N, clamped by dpmc to [0, max_thrust] */
    double azimuth[DPMC_MAX_THRUSTERS]; /* rad, body */
} dpmc_controller_output;

#ifdef __cplusplus
extern "C" {
#endif

/* Returns DPMC_CONTROLLER_ABI_VERSION; dpmc refuses a library with another. */
uint32_t dpmc_controller_abi_version(void);
/* One realisation's controller, or NULL with a message (at most error_len bytes, NUL-terminated). */
void *dpmc_controller_create(const dpmc_controller_setup *setup, char *error, size_t error_len);
/* One step: 0, or a non-zero code, which stops the campaign. */
int32_t dpmc_controller_step(void *state, const dpmc_controller_input *input, dpmc_controller_output *output);
void dpmc_controller_destroy(void *state);

#ifdef __cplusplus
}
#endif

#endif /* DPMC_CONTROLLER_H */
