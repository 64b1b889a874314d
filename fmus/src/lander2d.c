/*
 * Lander2D model layer: physics (eq:dynamics), exact camera geometry (eq:height), ideal local flow divergences
 * (eq:observation, eq:observation2), actuators, fixed-step RK4 and touchdown location. No FMI types here.
 */
#include "lander2d.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define DEG (3.14159265358979323846 / 180.0)
#define ALPHA_LIMIT_RAD (89.0 * DEG)
#define CONTACT_TIME_TOL_S 1e-14
#define CONTACT_MAX_ITER 200

void model_log(const Model *mod, Status status, const char *fmt, ...) {
    if (!mod->log || (status == ST_OK && !mod->logging_on)) return;
    char message[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof(message), fmt, args);
    va_end(args);
    mod->log(mod->env, mod->instance_name, status, status == ST_OK ? "logEvents" : "logStatusError", message);
}

/* Defaults (documented in the model description): a 0.7 kg lander under Mars gravity, 10 m above flat ground. */
void model_set_defaults(ModelData *d) {
    memset(d, 0, sizeof(*d));
    d->p.m = 0.7;
    d->p.Ixx = 0.01;
    d->p.g = 3.721;
    d->p.b_c = 0.15;
    d->p.alpha = 0.0;
    d->p.Y0 = 0.0;
    d->p.Z0 = 10.0;
    d->p.phi0 = 0.0;
    d->p.vY0 = 0.0;
    d->p.vZ0 = 0.0;
    d->p.omega0 = 0.0;
    d->p.tau_u1 = 0.0;
    d->p.tau_u2 = 0.0;
    d->p.u1_max = 8.0;
    d->p.u2_max = 0.2;
    d->p.h_contact = 0.1;
    d->p.internal_step = 1e-3;
}

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static double saturated_u1(const ModelData *d) { return clamp(d->u1, 0.0, d->p.u1_max); }
static double saturated_u2(const ModelData *d) { return clamp(d->u2, -d->p.u2_max, d->p.u2_max); }

/* Camera heights, exact form of eq:height. */
static void camera_heights(const Parameters *p, const double *x, double *h, double *h_L, double *h_R) {
    const double ta = tan(p->alpha);
    const double dh = p->b_c * sin(x[X_PHI]) - p->b_c * cos(x[X_PHI]) * ta; /* Delta h_phi - Delta h_alpha */
    *h = x[X_Z] - x[X_Y] * ta;
    *h_L = *h - dh;
    *h_R = *h + dh;
}

/* Height of the lower foot above the terrain minus nothing: zero exactly at touchdown. */
static double contact_function(const Parameters *p, const double *x) {
    double h, h_L, h_R;
    camera_heights(p, x, &h, &h_L, &h_R);
    return fmin(h_L, h_R) - p->h_contact;
}

/* State derivative: eq:dynamics with the applied (lagged, saturated) inputs and the disturbances, and the
 * actuator lags. */
static void derivatives(const ModelData *d, const double *x, double u1s, double u2s, double *dx) {
    const Parameters *p = &d->p;
    dx[X_Y] = x[X_VY];
    dx[X_Z] = x[X_VZ];
    dx[X_PHI] = x[X_OMEGA];
    dx[X_VY] = -(x[X_U1A] / p->m) * sin(x[X_PHI]);
    dx[X_VZ] = (x[X_U1A] / p->m) * cos(x[X_PHI]) - p->g;
    dx[X_OMEGA] = x[X_U2A] / p->Ixx;
    /* Disturbances act on the body as external force and moment; added only when set, so that an undisturbed
     * landing computes exactly what it computed before these inputs existed. */
    if (d->f_dist_Y != 0.0) dx[X_VY] += d->f_dist_Y / p->m;
    if (d->f_dist_Z != 0.0) dx[X_VZ] += d->f_dist_Z / p->m;
    if (d->m_dist != 0.0) dx[X_OMEGA] += d->m_dist / p->Ixx;
    dx[X_U1A] = p->tau_u1 > 0.0 ? (u1s - x[X_U1A]) / p->tau_u1 : 0.0;
    dx[X_U2A] = p->tau_u2 > 0.0 ? (u2s - x[X_U2A]) / p->tau_u2 : 0.0;
}

/* One classical RK4 step of size dt from x0 into x1 (inputs held constant over the step). */
static void rk4(const ModelData *d, const double *x0, double dt, double *x1) {
    const double u1s = saturated_u1(d), u2s = saturated_u2(d);
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], xt[N_STATES];
    int i;
    derivatives(d, x0, u1s, u2s, k1);
    for (i = 0; i < N_STATES; i++) xt[i] = x0[i] + 0.5 * dt * k1[i];
    derivatives(d, xt, u1s, u2s, k2);
    for (i = 0; i < N_STATES; i++) xt[i] = x0[i] + 0.5 * dt * k2[i];
    derivatives(d, xt, u1s, u2s, k3);
    for (i = 0; i < N_STATES; i++) xt[i] = x0[i] + dt * k3[i];
    derivatives(d, xt, u1s, u2s, k4);
    for (i = 0; i < N_STATES; i++) x1[i] = x0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* Ideal actuators follow the saturated command instantly; lagged ones keep their state. */
static void apply_ideal_actuators(ModelData *d, double *x) {
    if (d->p.tau_u1 <= 0.0) x[X_U1A] = saturated_u1(d);
    if (d->p.tau_u2 <= 0.0) x[X_U2A] = saturated_u2(d);
}

/*
 * Locate the touchdown instant inside one RK4 step of size dt from x0 (contact function g0 > 0 at its start,
 * g1 <= 0 at its end): Illinois-modified regula falsi on theta -> g(rk4(x0, theta)), so the contact state is
 * the RK4 solution at the root, not an interpolation.
 */
static double locate_contact(const ModelData *d, const double *x0, double g0, double dt, double g1, double *xc) {
    double a = 0.0, fa = g0, b = dt, fb = g1, theta = dt;
    int side = 0, i;
    for (i = 0; i < CONTACT_MAX_ITER && b - a > CONTACT_TIME_TOL_S; i++) {
        double ft;
        theta = (a * fb - b * fa) / (fb - fa);
        if (!(theta > a && theta < b)) theta = 0.5 * (a + b);
        rk4(d, x0, theta, xc);
        ft = contact_function(&d->p, xc);
        if (ft == 0.0) return theta;
        if (ft > 0.0) {
            a = theta;
            fa = ft;
            if (side == 1) fb *= 0.5;
            side = 1;
        } else {
            b = theta;
            fb = ft;
            if (side == -1) fa *= 0.5;
            side = -1;
        }
    }
    theta = b; /* the end at which the foot has reached the terrain */
    rk4(d, x0, theta, xc);
    return theta;
}

static void latch_contact(ModelData *d, double t_contact, const double *xc) {
    d->contact = 1;
    d->t_contact = t_contact;
    memcpy(d->x_contact, xc, sizeof(d->x_contact));
    memcpy(d->x, xc, sizeof(d->x));
}

static int all_finite(const double *v, size_t n) {
    size_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* Every Parameters field with its name, for messages that say which parameter is wrong. */
#define PARAMETER_FIELD(name) {#name, offsetof(Parameters, name)}
static const struct {
    const char *name;
    size_t offset;
} PARAMETER_FIELDS[] = {
    PARAMETER_FIELD(m),      PARAMETER_FIELD(Ixx),    PARAMETER_FIELD(g),         PARAMETER_FIELD(b_c),
    PARAMETER_FIELD(alpha),  PARAMETER_FIELD(Y0),     PARAMETER_FIELD(Z0),        PARAMETER_FIELD(phi0),
    PARAMETER_FIELD(vY0),    PARAMETER_FIELD(vZ0),    PARAMETER_FIELD(omega0),    PARAMETER_FIELD(tau_u1),
    PARAMETER_FIELD(tau_u2), PARAMETER_FIELD(u1_max), PARAMETER_FIELD(u2_max),    PARAMETER_FIELD(h_contact),
    PARAMETER_FIELD(internal_step),
};
#undef PARAMETER_FIELD
/* Compile-time check that the table lists every field. */
typedef char parameter_fields_complete[sizeof(PARAMETER_FIELDS) / sizeof(PARAMETER_FIELDS[0]) ==
                                               sizeof(Parameters) / sizeof(double) ? 1 : -1];

static Status validate_parameters(const Model *mod) {
    const Parameters *p = &mod->d.p;
    size_t i;
    for (i = 0; i < sizeof(PARAMETER_FIELDS) / sizeof(PARAMETER_FIELDS[0]); i++) {
        const double value = *(const double *)((const char *)p + PARAMETER_FIELDS[i].offset);
        if (!isfinite(value)) {
            model_log(mod, ST_ERROR, "Parameter %s must be finite but is %g.", PARAMETER_FIELDS[i].name, value);
            return ST_ERROR;
        }
    }
#define REQUIRE(cond, ...)                 \
    if (!(cond)) {                         \
        model_log(mod, ST_ERROR, __VA_ARGS__); \
        return ST_ERROR;                   \
    }
    REQUIRE(p->m > 0.0, "Parameter m must be > 0 kg but is %.17g.", p->m);
    REQUIRE(p->Ixx > 0.0, "Parameter Ixx must be > 0 kg.m2 but is %.17g.", p->Ixx);
    REQUIRE(p->g >= 0.0, "Parameter g must be >= 0 m/s2 but is %.17g.", p->g);
    REQUIRE(p->b_c >= 0.0, "Parameter b_c must be >= 0 m but is %.17g.", p->b_c);
    REQUIRE(fabs(p->alpha) < ALPHA_LIMIT_RAD, "Parameter alpha must satisfy |alpha| < 89 deg but is %.17g rad.",
            p->alpha);
    REQUIRE(fabs(p->phi0) < 0.5 * 3.14159265358979323846, "Parameter phi0 must satisfy |phi0| < 90 deg but is %.17g rad.",
            p->phi0);
    REQUIRE(p->tau_u1 >= 0.0, "Parameter tau_u1 must be >= 0 s but is %.17g.", p->tau_u1);
    REQUIRE(p->tau_u2 >= 0.0, "Parameter tau_u2 must be >= 0 s but is %.17g.", p->tau_u2);
    REQUIRE(p->u1_max > 0.0, "Parameter u1_max must be > 0 N but is %.17g.", p->u1_max);
    REQUIRE(p->u2_max >= 0.0, "Parameter u2_max must be >= 0 N.m but is %.17g.", p->u2_max);
    REQUIRE(p->h_contact > 0.0, "Parameter h_contact must be > 0 m but is %.17g.", p->h_contact);
    REQUIRE(p->internal_step > 0.0, "Parameter internal_step must be > 0 s but is %.17g.", p->internal_step);
#undef REQUIRE
    return ST_OK;
}

Status model_initialize(Model *mod) {
    ModelData *d = &mod->d;
    double g0;
    Status status = validate_parameters(mod);
    if (status != ST_OK) return status;
    if (!isfinite(d->u1) || !isfinite(d->u2)) {
        model_log(mod, ST_ERROR, "Inputs u1 and u2 must be finite at initialisation (u1 = %g, u2 = %g).", d->u1, d->u2);
        return ST_ERROR;
    }
    d->x[X_Y] = d->p.Y0;
    d->x[X_Z] = d->p.Z0;
    d->x[X_PHI] = d->p.phi0;
    d->x[X_VY] = d->p.vY0;
    d->x[X_VZ] = d->p.vZ0;
    d->x[X_OMEGA] = d->p.omega0;
    d->x[X_U1A] = saturated_u1(d); /* actuators start at the initial command: no start-up transient */
    d->x[X_U2A] = saturated_u2(d);
    d->time = d->start_time;
    d->contact = 0;
    d->t_contact = 0.0;
    memset(d->x_contact, 0, sizeof(d->x_contact));
    g0 = contact_function(&d->p, d->x);
    if (g0 < -1e-9) {
        model_log(mod, ST_ERROR,
                  "Initial state puts a foot %.6g m below the terrain (min(h_L, h_R) must be >= h_contact = %.6g m).",
                  -g0, d->p.h_contact);
        return ST_ERROR;
    }
    if (g0 <= 0.0) latch_contact(d, d->time, d->x);
    d->initialized = 1;
    return ST_OK;
}

Status model_do_step(Model *mod, double t, double h) {
    ModelData *d = &mod->d;
    const double t_end = t + h;
    long n, k;
    double dt, x0[N_STATES], x1[N_STATES];
    if (!(h >= 0.0) || !isfinite(h)) {
        model_log(mod, ST_ERROR, "Expected communicationStepSize >= 0 but was %.16g.", h);
        return ST_ERROR;
    }
    if (fabs(t - d->time) > 1e-9 * fmax(1.0, fabs(t))) {
        model_log(mod, ST_ERROR, "Expected currentCommunicationPoint = %.16g but was %.16g.", d->time, t);
        return ST_ERROR;
    }
    if (!isfinite(d->u1) || !isfinite(d->u2)) {
        model_log(mod, ST_ERROR, "Inputs must be finite (u1 = %g, u2 = %g).", d->u1, d->u2);
        return ST_ERROR;
    }
    if (d->contact || h == 0.0) {
        d->time = t_end; /* at rest after touchdown: outputs stay latched */
        return ST_OK;
    }
    /* Uniform sub-steps no longer than internal_step, sub-step times t + k*dt (never accumulated). */
    n = (long)ceil(h / d->p.internal_step - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
    memcpy(x0, d->x, sizeof(x0));
    apply_ideal_actuators(d, x0);
    for (k = 0; k < n; k++) {
        const double g0 = contact_function(&d->p, x0);
        double g1;
        rk4(d, x0, dt, x1);
        if (!all_finite(x1, N_STATES)) {
            model_log(mod, ST_ERROR, "State became non-finite at t = %.16g s.", t + (double)k * dt);
            return ST_ERROR;
        }
        g1 = contact_function(&d->p, x1);
        if (g1 <= 0.0) {
            double xc[N_STATES];
            const double theta = locate_contact(d, x0, g0, dt, g1, xc);
            latch_contact(d, t + (double)k * dt + theta, xc);
            model_log(mod, ST_OK, "Touchdown at t = %.12g s.", d->t_contact);
            d->time = t_end;
            return ST_OK;
        }
        memcpy(x0, x1, sizeof(x0));
    }
    memcpy(d->x, x0, sizeof(d->x));
    d->time = t_end;
    return ST_OK;
}

/* Outputs are computed from the current state (or, before initialisation, the initial state the parameters define). */
static void output_state(const ModelData *d, double *x) {
    if (d->initialized) {
        memcpy(x, d->x, sizeof(d->x));
        return;
    }
    x[X_Y] = d->p.Y0;
    x[X_Z] = d->p.Z0;
    x[X_PHI] = d->p.phi0;
    x[X_VY] = d->p.vY0;
    x[X_VZ] = d->p.vZ0;
    x[X_OMEGA] = d->p.omega0;
    x[X_U1A] = saturated_u1(d);
    x[X_U2A] = saturated_u2(d);
}

static double *parameter_slot(ModelData *d, unsigned vr) {
    switch (vr) {
        case VR_M: return &d->p.m;
        case VR_IXX: return &d->p.Ixx;
        case VR_G: return &d->p.g;
        case VR_B_C: return &d->p.b_c;
        case VR_ALPHA: return &d->p.alpha;
        case VR_Y0: return &d->p.Y0;
        case VR_Z0: return &d->p.Z0;
        case VR_PHI0: return &d->p.phi0;
        case VR_VY0: return &d->p.vY0;
        case VR_VZ0: return &d->p.vZ0;
        case VR_OMEGA0: return &d->p.omega0;
        case VR_TAU_U1: return &d->p.tau_u1;
        case VR_TAU_U2: return &d->p.tau_u2;
        case VR_U1_MAX: return &d->p.u1_max;
        case VR_U2_MAX: return &d->p.u2_max;
        case VR_H_CONTACT: return &d->p.h_contact;
        case VR_INTERNAL_STEP: return &d->p.internal_step;
        default: return NULL;
    }
}

static double *input_slot(ModelData *d, unsigned vr) {
    switch (vr) {
        case VR_U1: return &d->u1;
        case VR_U2: return &d->u2;
        case VR_F_DIST_Y: return &d->f_dist_Y;
        case VR_F_DIST_Z: return &d->f_dist_Z;
        case VR_M_DIST: return &d->m_dist;
        default: return NULL;
    }
}

static const char *input_name(unsigned vr) {
    switch (vr) {
        case VR_U1: return "u1";
        case VR_U2: return "u2";
        case VR_F_DIST_Y: return "F_dist_Y";
        case VR_F_DIST_Z: return "F_dist_Z";
        default: return "M_dist";
    }
}

Status model_get_real(const Model *mod, unsigned vr, double *value) {
    const ModelData *d = &mod->d;
    const Parameters *p = &d->p;
    double x[N_STATES], h, h_L, h_R, hdot, dhdot;
    double *slot = parameter_slot((ModelData *)d, vr);
    if (slot) {
        *value = *slot;
        return ST_OK;
    }
    switch (vr) {
        case VR_TIME: *value = d->time; return ST_OK;
        case VR_U1: *value = d->u1; return ST_OK;
        case VR_U2: *value = d->u2; return ST_OK;
        case VR_F_DIST_Y: *value = d->f_dist_Y; return ST_OK;
        case VR_F_DIST_Z: *value = d->f_dist_Z; return ST_OK;
        case VR_M_DIST: *value = d->m_dist; return ST_OK;
        case VR_T_CONTACT: *value = d->contact ? d->t_contact : 0.0; return ST_OK;
        case VR_Y_CONTACT: *value = d->contact ? d->x_contact[X_Y] : 0.0; return ST_OK;
        case VR_Z_CONTACT: *value = d->contact ? d->x_contact[X_Z] : 0.0; return ST_OK;
        case VR_PHI_CONTACT: *value = d->contact ? d->x_contact[X_PHI] : 0.0; return ST_OK;
        case VR_VY_CONTACT: *value = d->contact ? d->x_contact[X_VY] : 0.0; return ST_OK;
        case VR_VZ_CONTACT: *value = d->contact ? d->x_contact[X_VZ] : 0.0; return ST_OK;
        case VR_OMEGA_CONTACT: *value = d->contact ? d->x_contact[X_OMEGA] : 0.0; return ST_OK;
        default: break;
    }
    output_state(d, x);
    camera_heights(p, x, &h, &h_L, &h_R);
    hdot = x[X_VZ] - x[X_VY] * tan(p->alpha);
    dhdot = p->b_c * x[X_OMEGA] * cos(x[X_PHI] - p->alpha) / cos(p->alpha);
    switch (vr) {
        case VR_Y: *value = x[X_Y]; break;
        case VR_Z: *value = x[X_Z]; break;
        case VR_PHI: *value = x[X_PHI]; break;
        case VR_VY: *value = x[X_VY]; break;
        case VR_VZ: *value = x[X_VZ]; break;
        case VR_OMEGA: *value = x[X_OMEGA]; break;
        case VR_H: *value = h; break;
        case VR_H_L: *value = h_L; break;
        case VR_H_R: *value = h_R; break;
        case VR_HDOT: *value = hdot; break;
        case VR_HDOT_L: *value = hdot - dhdot; break;
        case VR_HDOT_R: *value = hdot + dhdot; break;
        case VR_DIV_L: *value = (hdot - dhdot) / h_L; break; /* eq:observation */
        case VR_DIV_R: *value = (hdot + dhdot) / h_R; break;
        case VR_VENTRAL_FLOW: *value = x[X_VY] / h; break; /* eq:observation2 */
        case VR_U1_APPLIED: *value = x[X_U1A]; break;
        case VR_U2_APPLIED: *value = x[X_U2A]; break;
        default:
            model_log(mod, ST_ERROR, "Unknown value reference %u for a Float64/Real variable.", vr);
            return ST_ERROR;
    }
    return ST_OK;
}

Status model_set_real(Model *mod, unsigned vr, double value) {
    ModelData *d = &mod->d;
    double *slot = parameter_slot(d, vr);
    if (slot) {
        if (d->initialized) {
            model_log(mod, ST_ERROR, "Parameter with value reference %u can only be set before initialisation.", vr);
            return ST_ERROR;
        }
        *slot = value;
        return ST_OK;
    }
    double *input = input_slot(d, vr);
    if (input) {
        if (!isfinite(value)) {
            model_log(mod, ST_ERROR, "Input %s must be finite but is %g.", input_name(vr), value);
            return ST_ERROR;
        }
        *input = value;
        return ST_OK;
    }
    model_log(mod, ST_ERROR, "Variable with value reference %u cannot be set.", vr);
    return ST_ERROR;
}

Status model_get_boolean(const Model *mod, unsigned vr, int *value) {
    if (vr != VR_CONTACT) {
        model_log(mod, ST_ERROR, "Unknown value reference %u for a Boolean variable.", vr);
        return ST_ERROR;
    }
    *value = mod->d.contact;
    return ST_OK;
}
