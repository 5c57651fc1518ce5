/* Newmark modal kernel: a + C(k) v + K(k) u = f(t) in an M-orthonormal basis.
 *
 * Reproduces rom.newmark_step (fmu_build/rom.py) exactly:
 *     K = k_c K_c + k_b K_b,  C = alpha I + beta K,
 *     f(t) = sin(2 pi f_load t) sum_j q_j b_j   (the loads, from absolute time),
 * integrated with Newmark's constant-average-acceleration rule at the fixed sub-step h.
 * At the start of every communication step the acceleration is re-equilibrated with the
 * inputs then in force, a = f(t) - C v - K u, so a change of k_c, k_b or of a load acts
 * at once. The effective matrix I + (h/2) C + (h^2/4) K is LU-factorised (partial
 * pivoting) and kept until k_c, k_b or a parameter it depends on changes.
 * Accelerometers read y = S a. */
#include <math.h>
#include <string.h>

#include "newmark_modal.h"

#define CM_PI 3.14159265358979323846
/* Relative tolerance for a communication step being a whole number of sub-steps. */
#define CM_MULTIPLE_TOLERANCE 1e-9

/* workspace layout: the key of the factorised matrices, then the doubles, then the pivots */
enum { KEY_VALID, KEY_K_C, KEY_K_B, KEY_ALPHA, KEY_BETA, KEY_STEP, KEY_LENGTH };

typedef struct {
    double *key, *stiffness, *damping, *lu, *force, *u_pred, *v_pred, *rhs;
    int *pivots;
} workspace;

static workspace views(cm_instance *instance, int n) {
    workspace w;
    double *p = (double *)instance->workspace;
    size_t nn = (size_t)n * n;
    w.key = p;
    w.stiffness = w.key + KEY_LENGTH;
    w.damping = w.stiffness + nn;
    w.lu = w.damping + nn;
    w.force = w.lu + nn;
    w.u_pred = w.force + n;
    w.v_pred = w.u_pred + n;
    w.rhs = w.v_pred + n;
    w.pivots = (int *)(w.rhs + n);
    return w;
}

static const cm_newmark_modal *data_of(const cm_instance *instance) {
    return (const cm_newmark_modal *)instance->model->kernel_data;
}

/* kernel state: the modal displacements u, velocities v and accelerations a (n each) */
static double *motion_of(const cm_instance *instance) { return (double *)instance->kernel_state; }

static size_t state_size(const void *data) {
    return 3 * (size_t)((const cm_newmark_modal *)data)->n_modes * sizeof(double);
}

static size_t workspace_size(const void *data) {
    size_t n = (size_t)((const cm_newmark_modal *)data)->n_modes;
    return (KEY_LENGTH + 3 * n * n + 4 * n) * sizeof(double) + n * sizeof(int);
}

/* The factorised matrices are rebuilt on the next refresh or step. */
static void reset(cm_instance *instance) { ((double *)instance->workspace)[KEY_VALID] = 0.0; }


/* In-place LU factorisation with partial pivoting; 0 if the matrix is singular. */
static int lu_factor(double *a, int *pivots, int n) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double largest = fabs(a[(size_t)k * n + k]);
        for (i = k + 1; i < n; i++) {
            double candidate = fabs(a[(size_t)i * n + k]);
            if (candidate > largest) largest = candidate, p = i;
        }
        if (largest == 0.0) return 0;
        pivots[k] = p;
        if (p != k)
            for (j = 0; j < n; j++) {
                double swap = a[(size_t)k * n + j];
                a[(size_t)k * n + j] = a[(size_t)p * n + j];
                a[(size_t)p * n + j] = swap;
            }
        for (i = k + 1; i < n; i++) {
            double factor = a[(size_t)i * n + k] /= a[(size_t)k * n + k];
            for (j = k + 1; j < n; j++) a[(size_t)i * n + j] -= factor * a[(size_t)k * n + j];
        }
    }
    return 1;
}

/* Solves (LU) x = b in place in b. */
static void lu_solve(const double *lu, const int *pivots, int n, double *b) {
    int i, j;
    for (i = 0; i < n; i++) {
        if (pivots[i] != i) {
            double swap = b[i];
            b[i] = b[pivots[i]];
            b[pivots[i]] = swap;
        }
    }
    for (i = 1; i < n; i++)
        for (j = 0; j < i; j++) b[i] -= lu[(size_t)i * n + j] * b[j];
    for (i = n - 1; i >= 0; i--) {
        for (j = i + 1; j < n; j++) b[i] -= lu[(size_t)i * n + j] * b[j];
        b[i] /= lu[(size_t)i * n + i];
    }
}

static fmi2Status check_parameters(cm_instance *instance, const cm_newmark_modal *model) {
    double h = instance->reals[model->slot_integration_step];
    double frequency = instance->reals[model->slot_load_frequency];
    if (!(h > 0.0) || !isfinite(h)) return cm_fail(instance, "integration_step %g s must be positive", h);
    if (!isfinite(frequency)) return cm_fail(instance, "load_frequency %g Hz must be finite", frequency);
    return fmi2OK;
}

/* K, C and the factorised effective matrix for the stiffness multipliers in force. */
static fmi2Status ensure_matrices(cm_instance *instance, const cm_newmark_modal *model, workspace w) {
    const int n = model->n_modes;
    const double k_c = instance->reals[model->slot_k_c], k_b = instance->reals[model->slot_k_b];
    const double alpha = instance->reals[model->slot_rayleigh_alpha];
    const double beta = instance->reals[model->slot_rayleigh_beta];
    const double h = instance->reals[model->slot_integration_step];
    size_t i, nn = (size_t)n * n;
    if (w.key[KEY_VALID] == 1.0 && w.key[KEY_K_C] == k_c && w.key[KEY_K_B] == k_b && w.key[KEY_ALPHA] == alpha &&
        w.key[KEY_BETA] == beta && w.key[KEY_STEP] == h)
        return fmi2OK;
    for (i = 0; i < nn; i++) {
        size_t row = i / n, column = i % n;
        double identity = row == column ? 1.0 : 0.0;
        w.stiffness[i] = k_c * model->stiffness_columns[i] + k_b * model->stiffness_beam[i];
        w.damping[i] = alpha * identity + beta * w.stiffness[i];
        w.lu[i] = identity + (h / 2) * w.damping[i] + (h * h / 4) * w.stiffness[i];
    }
    w.key[KEY_VALID] = 0.0;
    if (!lu_factor(w.lu, w.pivots, n))
        return cm_fail(instance, "the Newmark effective matrix is singular for k_c = %g, k_b = %g", k_c, k_b);
    w.key[KEY_VALID] = 1.0;
    w.key[KEY_K_C] = k_c;
    w.key[KEY_K_B] = k_b;
    w.key[KEY_ALPHA] = alpha;
    w.key[KEY_BETA] = beta;
    w.key[KEY_STEP] = h;
    return fmi2OK;
}

static void load_vector(cm_instance *instance, const cm_newmark_modal *model, double t, double *force) {
    const int n = model->n_modes, p = model->n_loads;
    const double frequency = instance->reals[model->slot_load_frequency];
    const double phase = sin(2 * CM_PI * frequency * t);
    int i, j;
    for (i = 0; i < n; i++) {
        double sum = 0.0;
        for (j = 0; j < p; j++) sum += instance->reals[model->slot_first_load + j] * model->load_shapes[(size_t)j * n + i];
        force[i] = phase * sum;
    }
}

/* out = force - C v - K u */
static void residual(int n, const double *force, const double *damping, const double *v, const double *stiffness,
                     const double *u, double *out) {
    int i, j;
    for (i = 0; i < n; i++) {
        double cv = 0.0, ku = 0.0;
        for (j = 0; j < n; j++) cv += damping[(size_t)i * n + j] * v[j];
        for (j = 0; j < n; j++) ku += stiffness[(size_t)i * n + j] * u[j];
        out[i] = force[i] - cv - ku;
    }
}

static void update_outputs(cm_instance *instance, const cm_newmark_modal *model, const double *a) {
    const int n = model->n_modes;
    int i, j;
    for (j = 0; j < model->n_outputs; j++) {
        double y = 0.0;
        for (i = 0; i < n; i++) y += model->output_matrix[(size_t)j * n + i] * a[i];
        instance->reals[model->slot_first_output + j] = y;
    }
    cm_add_sensor_noise(instance, &model->noise, model->slot_first_output, model->n_outputs);
}

static fmi2Status equilibrate(cm_instance *instance, const cm_newmark_modal *model, workspace w) {
    const int n = model->n_modes;
    double *u = motion_of(instance), *v = u + n, *a = v + n;
    fmi2Status status = check_parameters(instance, model);
    if (status != fmi2OK) return status;
    status = ensure_matrices(instance, model, w);
    if (status != fmi2OK) return status;
    load_vector(instance, model, instance->header->time, w.force);
    residual(n, w.force, w.damping, v, w.stiffness, u, a);
    return fmi2OK;
}

static fmi2Status refresh(cm_instance *instance) {
    const cm_newmark_modal *model = data_of(instance);
    workspace w = views(instance, model->n_modes);
    fmi2Status status;
    /* between steps the outputs stay those at the end of the last step */
    if (instance->header->mode != CM_INITIALIZATION_MODE) return fmi2OK;
    status = equilibrate(instance, model, w);
    if (status == fmi2OK) update_outputs(instance, model, motion_of(instance) + 2 * model->n_modes);
    return status;
}

static fmi2Status do_step(cm_instance *instance, double step) {
    const cm_newmark_modal *model = data_of(instance);
    const int n = model->n_modes;
    workspace w = views(instance, n);
    double *u = motion_of(instance), *v = u + n, *a = v + n;
    const double h = instance->reals[model->slot_integration_step];
    const double t0 = instance->header->time;
    double ratio = step / h;
    long count = lround(ratio), k;
    int i;
    fmi2Status status;
    char given[32], sub_step[32];
    if (count < 1 || fabs(ratio - (double)count) > CM_MULTIPLE_TOLERANCE * fmax(1.0, ratio))
        return cm_fail(instance, "fmi2DoStep: communication step %s s is not a multiple of integration_step %s s",
                       cm_number(given, sizeof given, step), cm_number(sub_step, sizeof sub_step, h));
    status = equilibrate(instance, model, w);
    if (status != fmi2OK) return status;
    for (k = 0; k < count; k++) {
        double t_next = t0 + (double)(k + 1) * h;
        for (i = 0; i < n; i++) {
            w.u_pred[i] = u[i] + h * v[i] + (h * h / 4) * a[i];
            w.v_pred[i] = v[i] + (h / 2) * a[i];
        }
        load_vector(instance, model, t_next, w.force);
        residual(n, w.force, w.damping, w.v_pred, w.stiffness, w.u_pred, w.rhs);
        lu_solve(w.lu, w.pivots, n, w.rhs);
        for (i = 0; i < n; i++) {
            a[i] = w.rhs[i];
            u[i] = w.u_pred[i] + (h * h / 4) * a[i];
            v[i] = w.v_pred[i] + (h / 2) * a[i];
        }
    }
    instance->header->time = t0 + (double)count * h;
    cm_next_noise_sample(instance, &model->noise);
    update_outputs(instance, model, a);
    return fmi2OK;
}

const cm_kernel cm_newmark_modal_kernel = {.state_size = state_size, .workspace_size = workspace_size, .reset = reset,
                                           .refresh = refresh, .do_step = do_step};
