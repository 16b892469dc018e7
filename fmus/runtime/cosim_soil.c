/*
 * The SCM soil grid (fmus/scm, docs/scm.md) as contact_model 3 of a plant's wheels.
 *
 * Included by cosim_runtime.c when the build found the model's soil port
 * (fmus/soil_port.py: COSIM_SOIL_WHEELS > 0 and the value-reference tables
 * cosim_soil_vr_*). rumoca 0.9.13 has no external functions, so the runtime
 * closes the loop: at every derivative evaluation it reads the wheel bodies
 * (centre, spin axis, rotation angle, velocity, angular velocity; inertial
 * axes, z up) from the model's values, asks the grid for each wheel's force
 * and torque about its centre, and writes them into the model's scm_force and
 * scm_torque before the derivatives are computed.
 *
 * RK4 contract (scm.h): the final evaluation of an accepted sub-step commits
 * (plastic sinkage, shear displacement, bulldozing) and takes the wrenches the
 * commit returns; they are the soil's wrenches at the sub-step's end, so the
 * next sub-step's k1, the event iterations and the evaluation at the start of
 * fmi2DoStep (all at that state) keep them. The stages k2..k4 evaluate the grid
 * (scm_coupling = 0: three evaluations and one commit per sub-step, the soil
 * integrated as part of RK4) or hold the wrenches of the sub-step's start
 * (scm_coupling = 1: one commit per sub-step, the soil coupled by a zero-order
 * hold over the sub-step as Project Chrono's SCM couples it over its step).
 *
 * The grid is created in fmi2ExitInitializationMode (parameters are final
 * there) when at least one wheel has contact_model = 3, freed by fmi2Reset and
 * fmi2FreeInstance. Its initial surface is the plant's rigid terrain z_g:
 * tan_0*x + jump_1*L(x - x_1) + jump_2*L(x - x_2) with the rounded ramp L of
 * fmus/modelica/Terrain.mo, plus sum_k a_k sin(kx_k x + ky_k y + phase_k); or
 * with terrain = 3 the height map (cosim_heightmap.c).
 */

#include "scm.h"

#define COSIM_SOIL_REFUSED "SCM: a wheel pose was refused by the soil grid (NaN, or a drive " \
                           "axis within 26 deg of the vertical) or memory ran out"

enum {   /* order of fmus/soil_port.py PARAMETERS */
    COSIM_SOIL_P_CELL, COSIM_SOIL_P_K, COSIM_SOIL_P_R, COSIM_SOIL_P_GROUSERS,
    COSIM_SOIL_P_GROUSER_HEIGHT, COSIM_SOIL_P_GROUSER_THICKNESS, COSIM_SOIL_P_BULLDOZING,
    COSIM_SOIL_P_RADIUS, COSIM_SOIL_P_WIDTH, COSIM_SOIL_P_K_C, COSIM_SOIL_P_K_PHI,
    COSIM_SOIL_P_N, COSIM_SOIL_P_COHESION, COSIM_SOIL_P_PHI, COSIM_SOIL_P_K_J,
    COSIM_SOIL_P_T0, COSIM_SOIL_P_J1, COSIM_SOIL_P_X1, COSIM_SOIL_P_J2, COSIM_SOIL_P_X2,
    COSIM_SOIL_P_W, COSIM_SOIL_P_COUPLING, COSIM_SOIL_P_R_SHEAR, COSIM_SOIL_N_PARAMETERS
};

typedef struct {
    double t0, j1, x1, j2, x2, w;   /* kinks of Terrain.height */
    int n_waves;
    double amplitude[COSIM_SOIL_WAVES > 0 ? COSIM_SOIL_WAVES : 1];
    double kx[COSIM_SOIL_WAVES > 0 ? COSIM_SOIL_WAVES : 1];
    double ky[COSIM_SOIL_WAVES > 0 ? COSIM_SOIL_WAVES : 1];
    double phase[COSIM_SOIL_WAVES > 0 ? COSIM_SOIL_WAVES : 1];
} CosimSoilSurface;

typedef struct {
    scm_terrain* terrain;               /* NULL: no wheel on SCM */
    int n;                              /* wheels on the grid */
    int wheel[COSIM_SOIL_WHEELS];       /* model wheel (0-based) of grid wheel k */
    scm_wheel_state state[COSIM_SOIL_WHEELS];
    scm_wrench wrench[COSIM_SOIL_WHEELS];
    CosimSoilSurface surface;
    double cell;                        /* grid spacing [m]; node (i, j) at (i cell, j cell) */
    int hold;                           /* scm_coupling = 1: the stages hold the wrenches */
    int failed;                         /* an SCM call failed: fmi2DoStep reports it */
} CosimSoil;

/* Rounded ramp L(s) = (s + |s| + w*log(1 + exp(-2|s|/w)))/2 as Terrain.kinkRamp writes it. */
static double cosim_soil_ramp(double s, double w) {
    double decay = fabs(s) < 20 * w ? exp(-2 * fabs(s) / w) : 0;
    return 0.5 * (s + fabs(s) + (decay > 0 ? w * log(1 + decay) : 0));
}

static double cosim_soil_height(double x, double y, void* user) {
    const CosimSoilSurface* p = (const CosimSoilSurface*)user;
    double z = p->t0 * x + (fabs(p->j1) > 0 ? p->j1 * cosim_soil_ramp(x - p->x1, p->w) : 0)
               + (fabs(p->j2) > 0 ? p->j2 * cosim_soil_ramp(x - p->x2, p->w) : 0);
    double waves = 0;
    for (int k = 0; k < p->n_waves; k++) {
        waves += p->amplitude[k] * sin(p->kx[k] * x + p->ky[k] * y + p->phase[k]);
    }
    return z + waves;
}

static double cosim_soil_value(ModelInstance* m, fmi2ValueReference vr) {
    double v = 0;
    get_real_by_vr(m, vr, &v);
    return v;
}

/* Create the grid if a wheel has contact_model = 3, its initial surface the height map
 * (terrain 3) or else the model's kinks and waves. Returns 0, or -1 with a message. */
static int cosim_soil_create(CosimSoil* soil, ModelInstance* m, const CosimHeightmap* map,
                             char* message, size_t size) {
    soil->terrain = NULL;
    soil->n = 0;
    soil->failed = 0;
    for (int i = 0; i < COSIM_SOIL_WHEELS; i++) {
        if (cosim_soil_value(m, cosim_soil_vr_contact_model[i]) == 3) soil->wheel[soil->n++] = i;
    }
    if (soil->n == 0) return 0;
    double p[COSIM_SOIL_N_PARAMETERS];
    for (int k = 0; k < COSIM_SOIL_N_PARAMETERS; k++) p[k] = cosim_soil_value(m, cosim_soil_vr_parameter[k]);
    CosimSoilSurface* s = &soil->surface;
    s->t0 = p[COSIM_SOIL_P_T0]; s->j1 = p[COSIM_SOIL_P_J1]; s->x1 = p[COSIM_SOIL_P_X1];
    s->j2 = p[COSIM_SOIL_P_J2]; s->x2 = p[COSIM_SOIL_P_X2]; s->w = p[COSIM_SOIL_P_W];
    s->n_waves = 0;   /* the components of non-zero amplitude */
#if COSIM_SOIL_WAVES > 0
    for (int k = 0; k < COSIM_SOIL_WAVES; k++) {
        double a = cosim_soil_value(m, cosim_soil_vr_wave_amplitude[k]);
        if (a == 0) continue;
        s->amplitude[s->n_waves] = a;
        s->kx[s->n_waves] = cosim_soil_value(m, cosim_soil_vr_wave_kx[k]);
        s->ky[s->n_waves] = cosim_soil_value(m, cosim_soil_vr_wave_ky[k]);
        s->phase[s->n_waves] = cosim_soil_value(m, cosim_soil_vr_wave_phase[k]);
        s->n_waves++;
    }
#endif
    scm_config c = scm_config_default();
    c.cell = soil->cell = p[COSIM_SOIL_P_CELL];
    soil->hold = p[COSIM_SOIL_P_COUPLING] == 1;
    c.soil.k_phi = p[COSIM_SOIL_P_K_PHI];
    c.soil.k_c = p[COSIM_SOIL_P_K_C];
    c.soil.n = p[COSIM_SOIL_P_N];
    c.soil.cohesion = p[COSIM_SOIL_P_COHESION];
    c.soil.phi = p[COSIM_SOIL_P_PHI];
    c.soil.k_janosi = p[COSIM_SOIL_P_K_J];
    c.soil.K_elastic = p[COSIM_SOIL_P_K];
    c.soil.R_damping = p[COSIM_SOIL_P_R];
    c.soil.R_shear = p[COSIM_SOIL_P_R_SHEAR];
    c.erosion_angle = c.soil.phi;
    c.bulldozing = p[COSIM_SOIL_P_BULLDOZING] != 0;
    c.height_fn = map ? cosim_heightmap_height : cosim_soil_height;
    c.height_user = map ? (void*)map : (void*)s;
    soil->terrain = scm_create(&c);
    if (!soil->terrain) {
        snprintf(message, size, "SCM: the soil grid could not be created (scm_cell = %.17g, soil "
                 "bw_* or scm_K/scm_R out of their range, or out of memory)", c.cell);
        return -1;
    }
    scm_wheel_geometry g = {p[COSIM_SOIL_P_RADIUS], p[COSIM_SOIL_P_WIDTH], (int)p[COSIM_SOIL_P_GROUSERS],
                            p[COSIM_SOIL_P_GROUSER_HEIGHT], p[COSIM_SOIL_P_GROUSER_THICKNESS]};
    for (int k = 0; k < soil->n; k++) {
        if (scm_add_wheel(soil->terrain, &g) != k) {
            snprintf(message, size, "SCM: wheel geometry refused (r_wheel = %.17g, b_wheel = %.17g, "
                     "scm_grousers = %d)", g.radius, g.width, g.n_grousers);
            scm_destroy(soil->terrain);
            soil->terrain = NULL;
            return -1;
        }
    }
    return 0;
}

static void cosim_soil_free(CosimSoil* soil) {
    if (soil->terrain) scm_destroy(soil->terrain);
    soil->terrain = NULL;
    soil->n = 0;
}

/* Whether the grid is called for this evaluation (else the model's wrenches stand). */
static int cosim_soil_calls(const CosimSoil* soil, CosimSoilCall call) {
    return call == COSIM_SOIL_EVALUATE || call == COSIM_SOIL_COMMIT
           || (call == COSIM_SOIL_STAGE && !soil->hold);
}

static void cosim_soil_read_body(ModelInstance* m, int i, scm_wheel_state* s) {
    for (int k = 0; k < 3; k++) {
        s->centre[k] = cosim_soil_value(m, cosim_soil_vr_centre[3 * i + k]);
        s->axis[k] = cosim_soil_value(m, cosim_soil_vr_axis[3 * i + k]);
        s->velocity[k] = cosim_soil_value(m, cosim_soil_vr_velocity[3 * i + k]);
        s->omega[k] = cosim_soil_value(m, cosim_soil_vr_omega[3 * i + k]);
    }
    s->angle = cosim_soil_value(m, cosim_soil_vr_angle[i]);
}

/* Read the wheel bodies (fresh: the caller ran the algebraic passes), evaluate the grid
 * at m->time (commit: make the sub-step ending there permanent, taking the wrenches the
 * commit returns) and write the wrenches into scm_force, scm_torque. */
static void cosim_soil_wrenches(CosimSoil* soil, ModelInstance* m, int commit) {
    for (int k = 0; k < soil->n; k++) cosim_soil_read_body(m, soil->wheel[k], &soil->state[k]);
    int status = SCM_OK;
    if (commit) {
        status = scm_commit(soil->terrain, soil->n, soil->state, m->time, soil->wrench);
    } else {
        for (int k = 0; k < soil->n && status == SCM_OK; k++) {
            status = scm_evaluate(soil->terrain, k, &soil->state[k], m->time, &soil->wrench[k]);
        }
    }
    if (status != SCM_OK) {
        soil->failed = 1;
        return;
    }
    for (int k = 0; k < soil->n; k++) {
        int i = soil->wheel[k];
        for (int a = 0; a < 3; a++) {
            set_real_by_vr(m, cosim_soil_vr_force[3 * i + a], soil->wrench[k].force[a]);
            set_real_by_vr(m, cosim_soil_vr_torque[3 * i + a], soil->wrench[k].torque[a]);
        }
    }
}

/* Copy the grid's stored (touched) nodes: inertial x, y [m], the initial surface h0
 * and the unloaded surface now, h_ref - s_pl [m]. Returns the number of stored nodes
 * (0 without a grid); copies at most capacity of them. */
static int cosim_soil_surface(const CosimSoil* soil, int capacity, double* x, double* y,
                              double* h0, double* surface) {
    if (!soil->terrain) return 0;
    int count = scm_node_count(soil->terrain);
    double cell = soil->cell;   /* scm_config_default(): node (0, 0) at the origin */
    for (int k = 0; k < count && k < capacity; k++) {
        int i, j;
        double h_ref, s_pl;
        scm_node_at(soil->terrain, k, &i, &j);
        scm_node(soil->terrain, i, j, &h0[k], &h_ref, &s_pl, NULL);
        x[k] = i * cell;
        y[k] = j * cell;
        surface[k] = h_ref - s_pl;
    }
    return count;
}
