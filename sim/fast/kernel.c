/* huauv fast simulator kernel: N control ticks of sim.simulator.Simulator in one call.
 *
 * Each tick does, in the order of Simulator._tick (the numpy reference in sim/medium.py):
 *   [inner-loop controller: the CasADi-generated huauv_ctrl_step, when bound]
 *   rotors: speed limits at each rotor's effective density (its immersion), exact asymmetric
 *           first-order motor lag scaled for the load, thrust and torque with the axial inflow
 *           (advance ratio) and the astern loss (medium.rotor_thrust)
 *   wrench: buoyancy, implicitly integrated drag and the added-mass (Kirchhoff) correction into
 *           xfrc_applied (medium.tick_wrench)
 *   mj_step x n_sub through libmujoco
 *   contact flag, freeze hold
 *   medium for the next tick: submersion over the hull grid, momentum conserved where the added
 *           mass grows, per-rotor immersion (ventilation curve), OU wind, buoyancy at the
 *           submerged centroid + cob offset
 *   [record the per-tick truth the navigation sensors need]
 *
 * The arithmetic follows the numpy reference's order; exp, pow and numpy's BLAS products may
 * differ from it in the last bit, so the two agree to rounding (the tests hold 1e-9 relative).
 * Compiled without -ffast-math and without FP contraction.
 */
#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define HUAUV_FAST_ABI 7
#define NGRID_MAX 512

/* ---- constants, set once per Simulator (Python: sim.fast.loader.Params) ---- */
typedef struct {
  int n_sub;
  int body_id;
  int ngrid;
  int pad_;
  double water_z;
  double cell_h;          /* grid cell height, m */
  double full_buoyancy;   /* N */
  double cob_h;           /* m */
  double grid[3 * NGRID_MAX]; /* (3, ngrid) row-major, body frame */
  double rotor_pos[12];   /* (3, 4) row-major, body frame */
  double drag[2][4][3];   /* [air, water][lin, quad, ang_lin, ang_quad][axis] */
  double added_mass[3];   /* body axes, fully submerged */
  double added_inertia[3];
  double mass;
  double inertia[3];
  double gravity;
  double spin_km[4];      /* -spin_i * km: reaction torque per newton of thrust */
  double dt_ctrl;
  double rho_air, rho_water;
  double kf_air;          /* N/(rad/s)^2 */
  double w_max_air;
  double tau_up, tau_down;
  double reversible;      /* 1: reversed thrust allowed on a rotor at least half wet */
  double rotor_radius;
  double vent_a, vent_b, vent_c; /* ventilation curve, sim.medium.rotor_immersion */
  double k_jt, k_jq;      /* inflow gains 2 pi / (D J_T0), 2 pi / (D J_Q0), s/m */
  double reverse_ratio;   /* astern thrust and torque / ahead at the same |n| */
} Params;

/* ---- the simulator's dynamic state (Python: sim.fast.loader.STATE) ---- */
enum {
  S_ROTOR_SPEED = 0,  /* 4 */
  S_ROTOR_CMD = 4,    /* 4 */
  S_THRUST = 8,       /* 4 */
  S_BUOY = 12,        /* 3 */
  S_FRAC = 15,        /* 1 */
  S_ROTOR_WATER = 16, /* 4 */
  S_ROT = 20,         /* 9 */
  S_WIND = 29,        /* 3: OU state (blows unstepped when the wind is off) */
  S_WIND_MEAN = 32,   /* 3 */
  S_WIND_E = 35,      /* exp(-dt / tau) */
  S_WIND_NOISE = 36,  /* sigma sqrt(1 - e^2) */
  S_WIND_ON = 37,
  S_CURRENT = 38,     /* 3 */
  S_FROZEN = 41,      /* flag */
  S_FROZEN_QPOS = 42, /* 7 */
  S_CONTACT = 49,     /* contact seen flag (sticky) */
  S_BUOY_T = 50,      /* 3: buoyancy moment about the CoM, world */
  S_TORQUE_EQ = 53,   /* 4: rotor torque / moment constant, N (medium.rotor_thrust) */
  S_SIZE = 57
};

/* per-tick record for the navigation sensors */
enum { R_TIME = 0, R_QPOS = 1, R_ROT = 8, R_OMEGA = 17, R_ACC = 20, R_SIZE = 23 };

typedef int (*casadi_fn)(const double** arg, double** res, long long* iw, double* w, int mem);

/* ---- a bound GeometricController (Python: sim.fast.loader.CtrlBinding) ---- */
typedef struct {
  casadi_fn fn;
  const double** arg;
  double** res;
  long long* iw;
  double* w;
  double* x;        /* state input (18) */
  double* sp;       /* setpoint input; sp[reset_idx] is the reset flag */
  double* mem;      /* memory input */
  double* w_out;    /* rotor speed output (4) */
  double* mem_out;  /* memory output */
  const double* x_bound; /* |x_i| <= x_bound_i, else invalid */
  long long nx;
  long long nmem;
  long long reset_idx;
  long long need_reset; /* in/out */
  double quat_tol;
  double last_cmd[4];   /* in/out: the last valid command */
  long long n_invalid;  /* out: ticks refused (state out of range, non-finite output) */
  long long n_calls;    /* out */
} CtrlBinding;

int huauv_fast_abi(void) { return HUAUV_FAST_ABI; }
int huauv_fast_sizeof_params(void) { return (int)sizeof(Params); }
int huauv_fast_sizeof_ctrl(void) { return (int)sizeof(CtrlBinding); }
int huauv_fast_state_size(void) { return S_SIZE; }
int huauv_fast_record_size(void) { return R_SIZE; }
int huauv_fast_mj_version(void) { return mj_version(); }

static inline double clip(double x, double lo, double hi) {
  /* numpy's clip: NaN passes through */
  return x < lo ? lo : (x > hi ? hi : x);
}

static inline double sign(double x) {
  return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x));
}

/* numpy's pairwise summation for a contiguous float64 array (n <= 128 branch and below) */
static double np_sum(const double* a, int n) {
  if (n < 8) {
    double r = 0.0;
    for (int i = 0; i < n; i++) r += a[i];
    return r;
  }
  if (n <= 128) {
    double r[8];
    int i;
    for (int j = 0; j < 8; j++) r[j] = a[j];
    for (i = 8; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; j++) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) res += a[i];
    return res;
  }
  int n2 = n / 2;
  n2 -= n2 % 8;
  return np_sum(a, n2) + np_sum(a + n2, n - n2);
}

/* controller: returns 0 ok, 1 kernel error */
static int controller_tick(const mjData* d, double* st, CtrlBinding* c) {
  double* x = c->x;
  const double* qpos = d->qpos;
  const double* qvel = d->qvel;
  x[0] = qpos[0]; x[1] = qpos[1]; x[2] = qpos[2];
  x[3] = qvel[0]; x[4] = qvel[1]; x[5] = qvel[2];
  x[6] = qpos[3]; x[7] = qpos[4]; x[8] = qpos[5]; x[9] = qpos[6];
  x[10] = qvel[3]; x[11] = qvel[4]; x[12] = qvel[5];
  x[13] = st[S_FRAC];
  for (int i = 0; i < 4; i++) x[14 + i] = st[S_ROTOR_WATER + i];
  int valid = x[13] >= 0.0;
  for (long long i = 0; i < c->nx; i++)
    if (!(fabs(x[i]) <= c->x_bound[i])) valid = 0;
  if (valid) {
    double qn = sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]);
    if (fabs(qn - 1.0) > c->quat_tol) valid = 0;
  }
  if (valid) {
    c->sp[c->reset_idx] = c->need_reset ? 1.0 : 0.0;
    c->n_calls++;
    if (c->fn(c->arg, c->res, c->iw, c->w, 0)) return 1;
    for (int i = 0; i < 4; i++)
      if (!isfinite(c->w_out[i])) valid = 0;
    for (long long i = 0; i < c->nmem; i++)
      if (!isfinite(c->mem_out[i])) valid = 0;
  }
  if (valid) {
    memcpy(c->mem, c->mem_out, sizeof(double) * (size_t)c->nmem);
    c->need_reset = 0;
    for (int i = 0; i < 4; i++) c->last_cmd[i] = c->w_out[i];
  } else {
    c->n_invalid++;
  }
  for (int i = 0; i < 4; i++) st[S_ROTOR_CMD + i] = c->last_cmd[i];
  return 0;
}

/* Simulator._apply_rotors / medium.motor_step, medium.rotor_axial_inflow, medium.rotor_thrust,
 * at each rotor's effective density */
static void apply_rotors(const Params* P, mjData* d, double* st) {
  const double* R = st + S_ROT;
  const double* vel = d->qvel;
  const double* om = d->qvel + 3;
  double rel_a[3], rel_w[3];
  for (int k = 0; k < 3; k++) {
    rel_a[k] = vel[k] - st[S_WIND + k];
    rel_w[k] = vel[k] - st[S_CURRENT + k];
  }
  /* body z of R^T x, as rt_mul */
  double vz_air = R[2] * rel_a[0] + R[5] * rel_a[1] + R[8] * rel_a[2];
  double vz_wat = R[2] * rel_w[0] + R[5] * rel_w[1] + R[8] * rel_w[2];
  for (int i = 0; i < 4; i++) {
    double wet = st[S_ROTOR_WATER + i];
    double rho = P->rho_air + wet * (P->rho_water - P->rho_air);
    double scale = sqrt(P->rho_air / rho);
    double hi = P->w_max_air * scale;
    double lo = (P->reversible != 0.0 && wet >= 0.5) ? -hi : 0.0;
    double w_cmd = clip(st[S_ROTOR_CMD + i], lo, hi);
    double w0 = clip(st[S_ROTOR_SPEED + i], lo, hi);
    int up = fabs(w_cmd) > fabs(w0);
    double tau = (up ? P->tau_up : P->tau_down) * scale;
    double e1 = exp(-P->dt_ctrl / tau);
    double a = w0 - w_cmd;
    double w1 = w_cmd + a * e1;
    double k1 = tau / P->dt_ctrl * (1.0 - e1);
    double k2 = tau / (2.0 * P->dt_ctrl) * (1.0 - e1 * e1);
    double mean_sq = w_cmd * w_cmd + 2.0 * w_cmd * a * k1 + a * a * k2;
    double signed_sq, mean_abs;
    if (w0 * w_cmd >= 0.0) {
      signed_sq = sign(w_cmd + w0) * mean_sq;
      mean_abs = fabs(w_cmd + a * k1);
    } else {
      double mid = w_cmd + a * exp(-P->dt_ctrl / (2.0 * tau));
      signed_sq = mid * fabs(mid);
      mean_abs = fabs(mid);
    }
    st[S_ROTOR_SPEED + i] = w1;
    double rot = om[0] * P->rotor_pos[4 + i] - om[1] * P->rotor_pos[i];
    double v_ax = (1.0 - wet) * vz_air + wet * vz_wat + rot;
    double kf = P->kf_air * (rho / P->rho_air);
    double eta = signed_sq < 0.0 ? P->reverse_ratio : 1.0;
    double thrust = kf * (signed_sq - P->k_jt * v_ax * mean_abs) * eta;
    st[S_TORQUE_EQ + i] = kf * (signed_sq - P->k_jq * v_ax * mean_abs) * eta;
    st[S_THRUST + i] = thrust;
    d->ctrl[i] = thrust;
  }
}

static inline void cross3(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

/* R^T x (world -> body), R row-major */
static inline void rt_mul(const double* R, const double* x, double* out) {
  for (int k = 0; k < 3; k++) out[k] = R[k] * x[0] + R[3 + k] * x[1] + R[6 + k] * x[2];
}

/* R x (body -> world) */
static inline void r_mul(const double* R, const double* x, double* out) {
  for (int k = 0; k < 3; k++) out[k] = R[3 * k] * x[0] + R[3 * k + 1] * x[1] + R[3 * k + 2] * x[2];
}

static inline double theta_div(double h, double D) {
  double hd = h * D;
  double t = 1.0 - 1.0 / (hd > 1e-300 ? hd : 1e-300);
  double theta = t > 0.5 ? t : 0.5;
  return 1.0 + theta * hd;
}

/* Simulator._apply_wrench / medium.tick_wrench: buoyancy, implicit drag, added mass (Kirchhoff)
 * into xfrc_applied for the coming tick */
static void apply_wrench(const Params* P, mjData* d, const double* st) {
  const double* R = st + S_ROT;
  const double frac = st[S_FRAC];
  const double one_m = 1.0 - frac;
  const double* vel = d->qvel;
  const double* om = d->qvel + 3;
  const double* wind = st + S_WIND;
  const double* cur = st + S_CURRENT;
  const double m = P->mass;
  double rel_a[3], rel_w[3], va[3], vr[3];
  for (int k = 0; k < 3; k++) {
    rel_a[k] = vel[k] - wind[k];
    rel_w[k] = vel[k] - cur[k];
  }
  rt_mul(R, rel_a, va);
  rt_mul(R, rel_w, vr);
  const double(*A)[3] = P->drag[0];
  const double(*W)[3] = P->drag[1];
  double Am[3], Mt[3], Mr[3], fd[3], Df[3], td[3], Dt[3];
  for (int k = 0; k < 3; k++) {
    Am[k] = frac * P->added_mass[k];
    Mt[k] = m + Am[k];
    Mr[k] = P->inertia[k] + frac * P->added_inertia[k];
    fd[k] = one_m * -(A[0][k] * va[k] + A[1][k] * fabs(va[k]) * va[k]) +
            frac * -(W[0][k] * vr[k] + W[1][k] * fabs(vr[k]) * vr[k]);
    Df[k] = one_m * (A[0][k] + 2.0 * A[1][k] * fabs(va[k])) +
            frac * (W[0][k] + 2.0 * W[1][k] * fabs(vr[k]));
    td[k] = one_m * -(A[2][k] * om[k] + A[3][k] * fabs(om[k]) * om[k]) +
            frac * -(W[2][k] * om[k] + W[3][k] * fabs(om[k]) * om[k]);
    Dt[k] = one_m * (A[2][k] + 2.0 * A[3][k] * fabs(om[k])) +
            frac * (W[2][k] + 2.0 * W[3][k] * fabs(om[k]));
  }
  const double* T = st + S_THRUST;
  const double* rp = P->rotor_pos; /* rows x, y, z */
  double tsum = 0.0, tx = 0.0, ty = 0.0, tz = 0.0, tz_rot = 0.0;
  for (int i = 0; i < 4; i++) {
    tsum += T[i];
    tx += rp[4 + i] * T[i];
    ty += rp[i] * T[i];
    tz += P->spin_km[i] * T[i];
    tz_rot += P->spin_km[i] * st[S_TORQUE_EQ + i];
  }
  double f_thr[3] = {0.0, 0.0, tsum};
  double t_thr[3] = {tx, -ty, tz};
  double t_rot[3] = {tx, -ty, tz_rot}; /* the reaction torque with K_Q(J); MuJoCo adds t_thr */
  double g_w[3] = {0.0, 0.0, -m * P->gravity};
  double gb_w[3], gb[3], tb[3];
  for (int k = 0; k < 3; k++) gb_w[k] = g_w[k] + st[S_BUOY + k];
  rt_mul(R, gb_w, gb);
  rt_mul(R, st + S_BUOY_T, tb);
  double Avr[3], c1[3], c2[3], ovr[3], Mw[3], c3[3], c4[3];
  for (int k = 0; k < 3; k++) Avr[k] = Am[k] * vr[k];
  cross3(om, Avr, c1);
  cross3(om, vr, ovr);
  for (int k = 0; k < 3; k++) Mw[k] = Mr[k] * om[k];
  cross3(om, Mw, c3);
  cross3(vr, Avr, c4);
  double alpha[3], omd[3];
  for (int k = 0; k < 3; k++) {
    c2[k] = Am[k] * ovr[k];
    double G = gb[k] + f_thr[k] - (c1[k] - c2[k]);
    double H = tb[k] + t_rot[k] - c3[k] - c4[k];
    alpha[k] = (G + fd[k]) / (Mt[k] * theta_div(P->dt_ctrl / Mt[k], Df[k]));
    omd[k] = (H + td[k]) / (Mr[k] * theta_div(P->dt_ctrl / Mr[k], Dt[k]));
  }
  double aw[3], fthr_w[3], Jw[3], cj[3], tq[3], tq_w[3];
  r_mul(R, alpha, aw);
  r_mul(R, f_thr, fthr_w);
  for (int k = 0; k < 3; k++) Jw[k] = P->inertia[k] * om[k];
  cross3(om, Jw, cj);
  for (int k = 0; k < 3; k++) tq[k] = P->inertia[k] * omd[k] + cj[k] - t_thr[k];
  r_mul(R, tq, tq_w);
  double* xf = d->xfrc_applied + 6 * P->body_id;
  for (int k = 0; k < 3; k++) {
    xf[k] = m * aw[k] - g_w[k] - fthr_w[k];
    xf[3 + k] = tq_w[k];
  }
}

/* Simulator._update_medium */
static void update_medium(const Params* P, mjData* d, double* st,
                          const double* wind_normal) {
  const double* pos = d->qpos;
  double* R = st + S_ROT;
  mju_quat2Mat(R, d->qpos + 3);

  /* submersion */
  const int n = P->ngrid;
  const double* gx = P->grid;
  const double* gy = P->grid + n;
  const double* gz = P->grid + 2 * n;
  double w[NGRID_MAX];
  double px[NGRID_MAX], py[NGRID_MAX], pz[NGRID_MAX];
  double az = fabs(R[8]);
  double h = P->cell_h * (az > 0.3 ? az : 0.3) + 1e-9;
  for (int j = 0; j < n; j++) {
    px[j] = R[0] * gx[j] + R[1] * gy[j] + R[2] * gz[j];
    py[j] = R[3] * gx[j] + R[4] * gy[j] + R[5] * gz[j];
    pz[j] = R[6] * gx[j] + R[7] * gy[j] + R[8] * gz[j];
    double z = pz[j] + pos[2];
    w[j] = clip((P->water_z - (z - h / 2.0)) / h, 0.0, 1.0);
  }
  double total = np_sum(w, n);
  double frac = total / (double)n;
  double cx = pos[0], cy = pos[1], cz = pos[2];
  if (total <= 0.0) {
    frac = 0.0;
  } else {
    double sx = 0.0, sy = 0.0, sz = 0.0;
    for (int j = 0; j < n; j++) {
      sx += px[j] * w[j];
      sy += py[j] * w[j];
      sz += pz[j] * w[j];
    }
    cx = pos[0] + sx / total;
    cy = pos[1] + sy / total;
    cz = pos[2] + sz / total;
  }
  /* momentum of body and entrained water conserved where the added mass grows
   * (medium.entry_velocity) */
  double frac_old = st[S_FRAC];
  if (frac > frac_old) {
    const double* cur = st + S_CURRENT;
    double rel[3], vr[3], vw[3];
    for (int k = 0; k < 3; k++) rel[k] = d->qvel[k] - cur[k];
    rt_mul(R, rel, vr);
    for (int k = 0; k < 3; k++) {
      double A = P->added_mass[k];
      vr[k] = vr[k] * ((P->mass + frac_old * A) / (P->mass + frac * A));
    }
    r_mul(R, vr, vw);
    for (int k = 0; k < 3; k++) {
      double J = P->inertia[k], Ja = P->added_inertia[k];
      d->qvel[k] = cur[k] + vw[k];
      d->qvel[3 + k] = d->qvel[3 + k] * ((J + frac_old * Ja) / (J + frac * Ja));
    }
  }
  st[S_FRAC] = frac;

  /* per-rotor immersion: the ventilation curve at each hub's depth */
  for (int i = 0; i < 4; i++) {
    double hz = pos[2] + (R[6] * P->rotor_pos[i] + R[7] * P->rotor_pos[4 + i] +
                          R[8] * P->rotor_pos[8 + i]);
    double x = (P->water_z - hz) / P->rotor_radius;
    double base = 1.0 - P->vent_b * x;
    base = base > 0.0 ? base : 0.0;
    double wet_new = clip(1.0 - P->vent_a * pow(base, P->vent_c), 0.0, 1.0);
    double wet_old = st[S_ROTOR_WATER + i];
    if (wet_new != wet_old) { /* medium.immersed_rotor_speed */
      double rho_old = P->rho_air + wet_old * (P->rho_water - P->rho_air);
      double rho_new = P->rho_air + wet_new * (P->rho_water - P->rho_air);
      st[S_ROTOR_SPEED + i] = st[S_ROTOR_SPEED + i] * sqrt(rho_old / rho_new);
    }
    st[S_ROTOR_WATER + i] = wet_new;
  }

  /* wind: the OU state steps when on; when off it blows as it is, unstepped */
  double* wind = st + S_WIND;
  if (st[S_WIND_ON] != 0.0 && wind_normal) {
    for (int k = 0; k < 3; k++) {
      double mean = st[S_WIND_MEAN + k];
      wind[k] = mean + (wind[k] - mean) * st[S_WIND_E] + st[S_WIND_NOISE] * wind_normal[k];
    }
  }

  /* buoyancy */
  double fb = frac * P->full_buoyancy;
  double tb[3] = {0.0, 0.0, 0.0};
  if (frac > 0.0) {
    double rx = cx + R[2] * P->cob_h - pos[0];
    double ry = cy + R[5] * P->cob_h - pos[1];
    /* cross(r, (0, 0, fb)) = (ry fb - rz 0, rz 0 - rx fb, rx 0 - ry 0) */
    double rz = cz + R[8] * P->cob_h - pos[2];
    tb[0] = ry * fb - rz * 0.0;
    tb[1] = rz * 0.0 - rx * fb;
    tb[2] = rx * 0.0 - ry * 0.0;
  }
  st[S_BUOY + 0] = 0.0;
  st[S_BUOY + 1] = 0.0;
  st[S_BUOY + 2] = fb;
  for (int k = 0; k < 3; k++) st[S_BUOY_T + k] = tb[k];
}

static int run_ticks(mjModel* m, mjData* d, const Params* P, double* st, CtrlBinding* ctrl,
                     int nticks, const double* wind_normals, double* rec);

/* Run nticks control ticks. wind_normals: (nticks, 3) standard normals, or NULL when the wind
 * is off. rec: (nticks, R_SIZE) per-tick truth, or NULL. ctrl: NULL when the rotor command in
 * st is held. Returns the number of ticks done (< nticks only on a controller kernel error). */
int huauv_fast_run(mjModel* m, mjData* d, const Params* P, double* st, CtrlBinding* ctrl,
                   int nticks, const double* wind_normals, double* rec, int profile) {
  /* The Python bindings install mjcb_time, which MuJoCo calls around every pipeline stage to
   * fill d->timer: about 30 clock reads per mj_step, a third of this model's step time. The
   * timers are diagnostics only (no physics reads them), so unless asked to profile the kernel
   * unsets the callback for its own steps and restores it before returning. */
  mjfTime saved_time = mjcb_time;
  if (!profile) mjcb_time = NULL;
  int done = run_ticks(m, d, P, st, ctrl, nticks, wind_normals, rec);
  mjcb_time = saved_time;
  return done;
}

static int run_ticks(mjModel* m, mjData* d, const Params* P, double* st, CtrlBinding* ctrl,
                     int nticks, const double* wind_normals, double* rec) {
  for (int t = 0; t < nticks; t++) {
    if (ctrl && controller_tick(d, st, ctrl)) return t;
    apply_rotors(P, d, st);
    apply_wrench(P, d, st);
    /* the IMU reports the mean acceleration over its sample (as a MEMS IMU's anti-alias filter
     * averages), i.e. the velocity change over the tick, not the last sub-step's qacc */
    double v0[3] = {d->qvel[0], d->qvel[1], d->qvel[2]};
    for (int k = 0; k < P->n_sub; k++) mj_step(m, d);
    if (d->ncon) st[S_CONTACT] = 1.0;
    if (st[S_FROZEN] != 0.0) {
      memcpy(d->qpos, st + S_FROZEN_QPOS, sizeof(double) * 7); /* nq == 7 (checked) */
      for (int k = 0; k < m->nv; k++) {
        d->qvel[k] = 0.0;
        d->qacc[k] = 0.0;
      }
      mj_kinematics(m, d);
    }
    update_medium(P, d, st, wind_normals ? wind_normals + 3 * t : NULL);
    if (rec) {
      double* r = rec + R_SIZE * t;
      r[R_TIME] = d->time;
      memcpy(r + R_QPOS, d->qpos, sizeof(double) * 7);
      memcpy(r + R_ROT, st + S_ROT, sizeof(double) * 9);
      memcpy(r + R_OMEGA, d->qvel + 3, sizeof(double) * 3);
      double dt_tick = P->n_sub * m->opt.timestep;
      for (int k = 0; k < 3; k++) r[R_ACC + k] = (d->qvel[k] - v0[k]) / dt_tick;
    }
  }
  return nticks;
}

/* ---- the observation's 20 ranges (Simulator.obs_ranges) -------------------------------------
 * RangeSensors.lidar(full=False) / RangeSensors.sonar(full=False) followed by reduce_to_obs,
 * with the random draws made by the caller (the same calls on the same Generator, chosen by the
 * sensor origin's height exactly as sim/sensors.py chooses them). mj_kinematics must be current.
 */
#define MAXRAY 128

typedef struct {
  int kind;          /* 0 LIDAR, 1 sonar */
  int site;
  int body_exclude;
  int nray;          /* LIDAR: beams; sonar: beams * elev_rays */
  int elev_rays;     /* sonar rays per beam */
  int nbins;
  int levelled;      /* 1: the rays turn with the heading only (sensors.level_rotation) */
  int pad_;
  double cutoff;     /* the sensor's max range */
  double obs_max;    /* reduce_to_obs: no return reads this */
  double water_z;
  double sigma;      /* LIDAR range noise */
  double speckle;    /* sonar relative intensity noise */
  double dropout_p;
  double bin_width;
  unsigned char groups[8]; /* mjNGROUP = 6 used */
  double dirs[3 * MAXRAY]; /* body-frame unit rays (nray, 3) */
} RayParams;

int huauv_fast_sizeof_rays(void) { return (int)sizeof(RayParams); }

/* normals: nray standard normals; uniforms: one per beam in the surface band, else NULL.
 * out: the 20 (or nbeams) observation ranges. Returns the number of beams. */
int huauv_fast_obs_ranges(const mjModel* m, mjData* d, const RayParams* R, const double* normals,
                          const double* uniforms, double* out) {
  const int n = R->nray;
  const double* origin = d->site_xpos + 3 * R->site;
  const double* rot = d->site_xmat + 9 * R->site;
  double lev[9];
  if (R->levelled) {
    double yaw = atan2(rot[3], rot[0]);
    double c = cos(yaw), s = sin(yaw);
    lev[0] = c; lev[1] = -s; lev[2] = 0.0;
    lev[3] = s; lev[4] = c; lev[5] = 0.0;
    lev[6] = 0.0; lev[7] = 0.0; lev[8] = 1.0;
    rot = lev;
  }
  double vec[3 * MAXRAY], dist[MAXRAY], nrm[3 * MAXRAY];
  int geomid[MAXRAY];
  for (int i = 0; i < n; i++) {
    const double* u = R->dirs + 3 * i;
    for (int k = 0; k < 3; k++)
      vec[3 * i + k] = u[0] * rot[3 * k] + u[1] * rot[3 * k + 1] + u[2] * rot[3 * k + 2];
  }
  mj_multiRay(m, d, origin, vec, R->groups, 1, R->body_exclude, geomid, dist,
              R->kind == 1 ? nrm : NULL, n, R->cutoff);
  const double oz = origin[2];
  const double nan = NAN;
  if (R->kind == 0) {
    for (int i = 0; i < n; i++) {
      double r = dist[i];
      if (geomid[i] < 0) r = nan;
      if (r > R->cutoff) r = nan;
      double hz = oz + vec[3 * i + 2] * (isnan(r) ? 0.0 : r);
      if (hz < R->water_z) r = nan;
      r += R->sigma * normals[i];
      if (uniforms && uniforms[i] < R->dropout_p) r = nan;
      r = clip(r, 0.0, R->cutoff);
      r = r < R->obs_max ? r : (isnan(r) ? r : R->obs_max);
      out[i] = isnan(r) ? R->obs_max : r;
    }
    return n;
  }
  const int ne = R->elev_rays;
  const int nb = n / ne;
  double s[MAXRAY];
  int bins[MAXRAY];
  for (int i = 0; i < n; i++) {
    double r = dist[i];
    if (geomid[i] < 0) r = nan;
    if (r > R->cutoff) r = nan;
    int hit = !isnan(r);
    double rz = isnan(r) ? 0.0 : r;
    double hz = oz + vec[3 * i + 2] * rz;
    hit = hit && hz < R->water_z;
    const double* nv = nrm + 3 * i;
    const double* v = vec + 3 * i;
    double strength = fabs(nv[0] * v[0] + nv[1] * v[1] + nv[2] * v[2]) * (hit ? 1.0 : 0.0);
    double b = rz / R->bin_width;
    double top = (double)(R->nbins - 1);
    bins[i] = (int)(b < top ? b : top);
    s[i] = strength * (1.0 + R->speckle * normals[i]);
  }
  for (int i = 0; i < nb; i++) {
    int best = 0;
    double best_total = 0.0;
    for (int j = 0; j < ne; j++) {
      double total = 0.0;
      for (int k = 0; k < ne; k++)
        total += (bins[i * ne + j] == bins[i * ne + k] ? 1.0 : 0.0) * s[i * ne + k];
      if (j == 0 || total > best_total) {
        best = j;
        best_total = total;
      }
    }
    double r = ((double)bins[i * ne + best] + 0.5) * R->bin_width;
    if (best_total < 0.1) r = nan;
    if (uniforms && uniforms[i] < R->dropout_p) r = nan;
    r = r < R->obs_max ? r : (isnan(r) ? r : R->obs_max);
    out[i] = isnan(r) ? R->obs_max : r;
  }
  return nb;
}
