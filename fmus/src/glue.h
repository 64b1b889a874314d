/*
 * The FMI-version-independent part of the FMI glue: instance modes, legal-call checks, status bookkeeping and
 * FMU state copies. Included by fmi3_glue.c and fmi2_glue.c (each binary compiles exactly one of them).
 */
#ifndef LANDER2D_GLUE_H
#define LANDER2D_GLUE_H

#include <stdlib.h>
#include <string.h>

#include "lander2d.h"

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_FAILED } Mode;

/* First member of each version's Instance struct. */
typedef struct {
    Model model;
    Mode mode;
} Frame;

#define ALLOWED(m) (1u << (m))
#define RUNNING (ALLOWED(MODE_INSTANTIATED) | ALLOWED(MODE_INITIALIZATION) | ALLOWED(MODE_STEP) | ALLOWED(MODE_TERMINATED))
#define ANY_MODE (RUNNING | ALLOWED(MODE_FAILED))
#define SETTABLE (ALLOWED(MODE_INSTANTIATED) | ALLOWED(MODE_INITIALIZATION) | ALLOWED(MODE_STEP))

/* 1 when `fn` may be called in the current mode (bitmask of allowed modes); logs and returns 0 otherwise. */
static int frame_check(Frame *f, const char *fn, unsigned allowed) {
    if (!f) return 0;
    if (!(allowed & ALLOWED(f->mode))) {
        model_log(&f->model, ST_ERROR, "%s must not be called in the current state (mode %d).", fn, f->mode);
        return 0;
    }
    return 1;
}

/* Pass a status through; Error and Fatal leave the instance unusable until reset. */
static Status frame_status(Frame *f, Status status) {
    if (status >= ST_ERROR) f->mode = MODE_FAILED;
    return status;
}

static void frame_init(Frame *f, const char *name, void *log_env, LogFunction log, int logging_on) {
    f->model.instance_name = name;
    f->model.env = log_env;
    f->model.log = log;
    f->model.logging_on = logging_on;
    model_set_defaults(&f->model.d);
    f->mode = MODE_INSTANTIATED;
}

static char *copy_name(const char *name) {
    const char *src = name ? name : "";
    char *dst = (char *)malloc(strlen(src) + 1);
    if (dst) strcpy(dst, src);
    return dst;
}

/* FMU state: a heap copy of the model data. */
static Status frame_get_state(Frame *f, void **state) {
    if (!state) return ST_ERROR;
    if (!*state) *state = malloc(sizeof(ModelData));
    if (!*state) return ST_ERROR;
    memcpy(*state, &f->model.d, sizeof(ModelData));
    return ST_OK;
}

static Status frame_set_state(Frame *f, const void *state) {
    if (!state) return ST_ERROR;
    memcpy(&f->model.d, state, sizeof(ModelData));
    f->mode = f->model.d.initialized ? MODE_STEP : MODE_INSTANTIATED;
    return ST_OK;
}

static void frame_free_state(void **state) {
    if (state) {
        free(*state);
        *state = NULL;
    }
}

static Status frame_serialize(const void *state, unsigned char *buffer, size_t size) {
    if (!state || size < sizeof(ModelData)) return ST_ERROR;
    memcpy(buffer, state, sizeof(ModelData));
    return ST_OK;
}

static Status frame_deserialize(const unsigned char *buffer, size_t size, void **state) {
    if (size != sizeof(ModelData) || !state) return ST_ERROR;
    if (!*state) *state = malloc(sizeof(ModelData));
    if (!*state) return ST_ERROR;
    memcpy(*state, buffer, sizeof(ModelData));
    return ST_OK;
}

#endif
