/* The SQP step of mpcgraph's NMPC in C (see hpipm.py): Gauss-Newton SQP iterations whose QPs are
   solved by HPIPM's OCP QP interior-point method, called through its C API (the libhpipm and
   libblasfeo shipped in the CasADi wheel).  hpipm.py prepends the CasADi-generated function
   QP_FUN (the stage blocks of the QP at an iterate), the sizes and the index tables.

   HPIPM's dimensions, QP, solution, arguments and workspaces are made once by mpc_create and
   reused by every call; a call writes only the numbers.  Stage 0 has no state (the measured
   state is eliminated), stages 1..NS have soft two-sided bounds on the states BOX_IDX, stage NS
   one soft general row when NT = 1 (the terminal region, linearised).

   With a condensing horizon N2 > 0 (settings[22]) the QP is partially condensed by HPIPM
   (d_part_cond_qp_*: N2 blocks of consecutive stages, each block's states but the first
   eliminated; the eliminated states' soft bounds become soft general rows with the same slacks)
   before the interior-point method, whose solution is expanded back to the full QP's, so that
   everything after the solve reads the full solution as without condensing.  The IPM's warm
   start and the caller's QP state are then the condensed QP's. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hpipm_d_ocp_qp.h"
#include "hpipm_d_ocp_qp_dim.h"
#include "hpipm_d_ocp_qp_ipm.h"
#include "hpipm_d_ocp_qp_sol.h"
#include "hpipm_d_ocp_qp_res.h"
#include "hpipm_d_part_cond.h"
#include "blasfeo_d_aux.h"

#define NXS 6
#define NSMAX (NB + NT)
#define MAXI(a, b) ((a) > (b) ? (a) : (b))

/* the outputs of QP_FUN, in order, and their sizes */
enum { O_B, O_b, O_A, O_Q, O_q, O_R, O_r, O_lbu, O_ubu, O_lbx, O_ubx, O_C, O_ug, N_OUT };
static const int OUT_SIZE[N_OUT] = {
    NS * NXS * NF, NS * NXS, MAXI(NS - 1, 1) * NXS * NXS, NS * NXS * NXS, NS * NXS, NS * NF * NF, NS * NF,
    NS * NF, NS * NF, NS * NB, NS * NB, NXS, 1};

typedef struct {
  struct d_ocp_qp_dim dim;
  struct d_ocp_qp qp;
  struct d_ocp_qp_sol sol;
  struct d_ocp_qp_ipm_arg arg[2]; /* 0: the configured mode, 1: ROBUST (retry) */
  struct d_ocp_qp_ipm_ws ws[2];
  int cond;                      /* > 0: the QP is partially condensed to cond stages before the IPM */
  struct d_ocp_qp_dim dim2;      /* the condensed QP, its solution, the condensing's arg and workspace */
  struct d_ocp_qp qp2;
  struct d_ocp_qp_sol sol2;
  struct d_part_cond_qp_arg pc_arg;
  struct d_part_cond_qp_ws pc_ws;
  int block[NS + 1];             /* stages per condensed block (the last block 0) */
  struct d_ocp_qp_dim *sdim;     /* what the IPM solves: the full QP, or the condensed one */
  struct d_ocp_qp *sqp;
  struct d_ocp_qp_sol *ssol;
  int nst;                       /* stages of the solved QP (NS, or cond) */
  void *mem[12];
  double *out[N_OUT];
  const double *fun_arg[QP_SZ_ARG];
  double *fun_res[QP_SZ_RES];
  long long int fun_iw[QP_SZ_IW + 1];
  double fun_w[QP_SZ_W + 1];
  double w[NWV], w_try[NWV], dw[NWV];
  const double *m_arg[MERIT_SZ_ARG];
  double *m_res[MERIT_SZ_RES];
  long long int m_iw[MERIT_SZ_IW + 1];
  double m_w[MERIT_SZ_W + 1];
  double m_J, m_gap, m_s[NS * NB + NT];
  int warm, solved; /* dual warm start configured; the solution holds a QP's multipliers */
  int shift;        /* shift the caller's QP state by one stage before the first QP of a sample */
  int *shift_src;   /* index map of that shift over the state buffer (n_state entries) */
  double *shifted;  /* the shifted state */
  double warm_mu;   /* > 0: recentre the warm start's pairs to products >= warm_mu and hot-start */
  double warm_cap;  /* > 0: HPIPM's clipping at 0.1, but no pair's product above warm_cap for it */
  int warm_t;       /* recompute the warm start's constraint slacks t from the new QP at the iterate */
  int warm_pi;      /* recompute the warm start's dynamics multipliers by the adjoint recursion */
  int n_ux[NS + 1], n_pi[NS + 1], n_c[NS + 1], n_state; /* sizes of the solved QP's solution vectors per stage */
} ctx_t;

/* the solved QP's solution (primal, dynamics multipliers, inequality multipliers and slacks of every
   stage; the condensed QP's with condensing): what the dual warm start of the next QP starts
   from, kept by the caller between samples */
int mpc_state_size(void *ctx) { return ((ctx_t *)ctx)->n_state; }

static void save_state(ctx_t *c, double *buf) {
  int off = 0;
  struct d_ocp_qp_sol *s = c->ssol;
  for (int k = 0; k <= c->nst; ++k) {
    blasfeo_unpack_dvec(c->n_ux[k], s->ux + k, 0, buf + off, 1); off += c->n_ux[k];
    if (k < c->nst) { blasfeo_unpack_dvec(c->n_pi[k], s->pi + k, 0, buf + off, 1); off += c->n_pi[k]; }
    blasfeo_unpack_dvec(c->n_c[k], s->lam + k, 0, buf + off, 1); off += c->n_c[k];
    blasfeo_unpack_dvec(c->n_c[k], s->t + k, 0, buf + off, 1); off += c->n_c[k];
  }
}

static void load_state(ctx_t *c, const double *buf) {
  int off = 0;
  struct d_ocp_qp_sol *s = c->ssol;
  for (int k = 0; k <= c->nst; ++k) {
    blasfeo_pack_dvec(c->n_ux[k], (double *)buf + off, 1, s->ux + k, 0); off += c->n_ux[k];
    if (k < c->nst) { blasfeo_pack_dvec(c->n_pi[k], (double *)buf + off, 1, s->pi + k, 0); off += c->n_pi[k]; }
    blasfeo_pack_dvec(c->n_c[k], (double *)buf + off, 1, s->lam + k, 0); off += c->n_c[k];
    blasfeo_pack_dvec(c->n_c[k], (double *)buf + off, 1, s->t + k, 0); off += c->n_c[k];
  }
}

void mpc_free(void *p) {
  ctx_t *c = (ctx_t *)p;
  if (!c) return;
  for (int i = 0; i < 12; ++i) free(c->mem[i]);
  for (int i = 0; i < N_OUT; ++i) free(c->out[i]);
  free(c->shift_src);
  free(c->shifted);
  free(c);
}

static void *zalloc(size_t n) { return calloc(1, n > 0 ? n : 1); }

/* extra: [split_step, lam0_min, t0_min, abs_form, pred_corr, cond_pred_corr, reg_prim, t0_init]
   (each negative: the mode's default), or NULL */
static void set_arg(struct d_ocp_qp_ipm_arg *arg, int mode, int iter_max, const double *tol, int warm, double mu0,
                    const double *extra) {
  d_ocp_qp_ipm_arg_set_default((enum hpipm_mode)mode, arg);
  if (extra) {
    int v;
    double d;
    if (extra[0] >= 0) { v = (int)extra[0]; d_ocp_qp_ipm_arg_set_split_step(&v, arg); }
    if (extra[1] > 0) { d = extra[1]; d_ocp_qp_ipm_arg_set_lam0_min(&d, arg); }
    if (extra[2] > 0) { d = extra[2]; d_ocp_qp_ipm_arg_set_t0_min(&d, arg); }
    if (extra[3] >= 0) arg->abs_form = (int)extra[3];
    if (extra[4] >= 0) { v = (int)extra[4]; d_ocp_qp_ipm_arg_set_pred_corr(&v, arg); }
    if (extra[5] >= 0) { v = (int)extra[5]; d_ocp_qp_ipm_arg_set_cond_pred_corr(&v, arg); }
    if (extra[6] > 0) { d = extra[6]; d_ocp_qp_ipm_arg_set_reg_prim(&d, arg); }
    if (extra[7] >= 0) { v = (int)extra[7]; d_ocp_qp_ipm_arg_set_t0_init(&v, arg); }
  }
  d_ocp_qp_ipm_arg_set_iter_max(&iter_max, arg);
  arg->stat_max = iter_max; /* convergence statistics of every iteration (mpc_last_stat) */
  d_ocp_qp_ipm_arg_set_warm_start(&warm, arg);
  if (mu0 > 0) d_ocp_qp_ipm_arg_set_mu0(&mu0, arg);
  double ts = tol[0], te = tol[1], ti = tol[2], tc = tol[3];
  d_ocp_qp_ipm_arg_set_tol_stat(&ts, arg);
  d_ocp_qp_ipm_arg_set_tol_eq(&te, arg);
  d_ocp_qp_ipm_arg_set_tol_ineq(&ti, arg);
  d_ocp_qp_ipm_arg_set_tol_comp(&tc, arg);
}

/* settings: [mode, iter_max, tol_stat, tol_eq, tol_ineq, tol_comp, robust iter_max, warm start
   (0: cold, 2: from the last QP's multipliers and slacks, 3: HPIPM's hot start), mu0 (0: HPIPM's
   default), shift (1: the caller's state shifted by one stage), then set_arg's extra entries,
   warm_mu, warm_cap, warm_t, warm_pi, the condensing horizon (0: none; else 1 .. NS), the IPM's
   ric_alg (negative: the mode's default), tau_min (0: the mode's default)] */
void *mpc_create(const double *settings) {
  ctx_t *c = (ctx_t *)zalloc(sizeof(ctx_t));
  if (!c) return NULL;
  int nx[NS + 1], nu[NS + 1], nbx[NS + 1], nbu[NS + 1], ng[NS + 1], ns[NS + 1];
  for (int k = 0; k <= NS; ++k) {
    nx[k] = k == 0 ? 0 : NXS;
    nu[k] = k < NS ? NF : 0;
    nbu[k] = nu[k];
    nbx[k] = k == 0 ? 0 : NB;
    ng[k] = k == NS ? NT : 0;
    ns[k] = k == 0 ? 0 : NB + (k == NS ? NT : 0);
  }
  c->mem[0] = zalloc(d_ocp_qp_dim_memsize(NS));
  d_ocp_qp_dim_create(NS, &c->dim, c->mem[0]);
  d_ocp_qp_dim_set_all(nx, nu, nbx, nbu, ng, ns, &c->dim);
  c->mem[1] = zalloc(d_ocp_qp_memsize(&c->dim));
  d_ocp_qp_create(&c->dim, &c->qp, c->mem[1]);
  c->mem[2] = zalloc(d_ocp_qp_sol_memsize(&c->dim));
  d_ocp_qp_sol_create(&c->dim, &c->sol, c->mem[2]);
  c->cond = (int)settings[22];
  if (c->cond < 0 || c->cond > NS) { mpc_free(c); return NULL; }
  c->sdim = &c->dim;
  c->sqp = &c->qp;
  c->ssol = &c->sol;
  if (c->cond) { /* the partially condensed QP: its dimensions from the blocks, made once */
    int N2 = c->cond;
    d_part_cond_qp_compute_block_size(NS, N2, c->block);
    c->mem[7] = zalloc(d_ocp_qp_dim_memsize(N2));
    d_ocp_qp_dim_create(N2, &c->dim2, c->mem[7]);
    d_part_cond_qp_compute_dim(&c->dim, c->block, &c->dim2);
    c->mem[8] = zalloc(d_ocp_qp_memsize(&c->dim2));
    d_ocp_qp_create(&c->dim2, &c->qp2, c->mem[8]);
    c->mem[9] = zalloc(d_ocp_qp_sol_memsize(&c->dim2));
    d_ocp_qp_sol_create(&c->dim2, &c->sol2, c->mem[9]);
    c->mem[10] = zalloc(d_part_cond_qp_arg_memsize(N2));
    d_part_cond_qp_arg_create(N2, &c->pc_arg, c->mem[10]);
    d_part_cond_qp_arg_set_default(&c->pc_arg);
    c->mem[11] = zalloc(d_part_cond_qp_ws_memsize(&c->dim, c->block, &c->dim2, &c->pc_arg));
    d_part_cond_qp_ws_create(&c->dim, c->block, &c->dim2, &c->pc_arg, &c->pc_ws, c->mem[11]);
    c->sdim = &c->dim2;
    c->sqp = &c->qp2;
    c->ssol = &c->sol2;
  }
  c->nst = c->sdim->N;
  c->n_state = 0;
  for (int k = 0; k <= c->nst; ++k) {
    struct d_ocp_qp_dim *d = c->sdim;
    c->n_ux[k] = d->nu[k] + d->nx[k] + 2 * d->ns[k];
    c->n_pi[k] = k < c->nst ? d->nx[k + 1] : 0;
    c->n_c[k] = 2 * (d->nbu[k] + d->nbx[k] + d->ng[k] + d->ns[k]);
    c->n_state += c->n_ux[k] + c->n_pi[k] + 2 * c->n_c[k];
  }
  for (int a = 0; a < 2; ++a) {
    c->mem[3 + a] = zalloc(d_ocp_qp_ipm_arg_memsize(c->sdim));
    d_ocp_qp_ipm_arg_create(c->sdim, &c->arg[a], c->mem[3 + a]);
  }
  c->warm = (int)settings[7];
  set_arg(&c->arg[0], (int)settings[0], (int)settings[1], settings + 2, c->warm, settings[8], settings + 10);
  if (settings[23] >= 0) { int r = (int)settings[23]; d_ocp_qp_ipm_arg_set_ric_alg(&r, &c->arg[0]); }
  if (settings[24] > 0) { double tm = settings[24]; d_ocp_qp_ipm_arg_set_tau_min(&tm, &c->arg[0]); }
  { /* the dynamics multipliers are needed in every mode: the SQP's merit penalty is set from them,
       the warm start reloads them, and with condensing expand_sol copies them into each block's
       last stage.  SPEED_ABS does not compute them by default: they then stayed the warm start's
       (or zero from a cold start), the line search weighed the dynamics gaps by a stale penalty,
       and with condensing the stale values grew without bound (seen at N2 = 5) */
    int one = 1;
    d_ocp_qp_ipm_arg_set_comp_dual_sol_eq(&one, &c->arg[0]);
  }
  set_arg(&c->arg[1], ROBUST, (int)settings[6], settings + 2, 0, 0.0, NULL);
  c->shift = (int)settings[9];
  c->warm_mu = settings[18];
  c->warm_cap = settings[19];
  c->warm_t = (int)settings[20];
  c->warm_pi = (int)settings[21];
  if (c->cond) c->shift = c->warm_t = c->warm_pi = 0, c->warm_mu = c->warm_cap = 0.0; /* full-QP stage maps */
  /* the shift map: stage k of the shifted state is stage k+1 of the given one (stages 1 .. NS-2,
     which have the same sizes); stage 0 takes the thrusts' entries of stage 1 (its only
     constraints are the thrust bounds); stages NS-1 and NS keep their own */
  c->shift_src = (int *)zalloc(sizeof(int) * c->n_state);
  c->shifted = (double *)zalloc(sizeof(double) * c->n_state);
  if (!c->shift_src || !c->shifted) { mpc_free(c); return NULL; }
  for (int i = 0; i < c->n_state; ++i) c->shift_src[i] = i;
  if (!c->cond) {
    int off[NS + 2];
    off[0] = 0;
    for (int k = 0; k <= NS; ++k) off[k + 1] = off[k] + c->n_ux[k] + c->n_pi[k] + 2 * c->n_c[k];
    for (int k = 1; k + 1 <= NS - 1; ++k)
      for (int i = 0; i < off[k + 1] - off[k]; ++i) c->shift_src[off[k] + i] = off[k + 1] + i;
    if (NS >= 2) {
      int s0 = off[1], nb1 = NF + NB; /* stage 1: ux [u x sl su], pi, lam [lb lg ub ug ls us], t alike */
      int d = 0, o = 0;
      for (int i = 0; i < NF; ++i) c->shift_src[d + i] = s0 + i; /* u */
      d += c->n_ux[0]; o = s0 + c->n_ux[1];
      for (int i = 0; i < c->n_pi[0]; ++i) c->shift_src[d + i] = o + i; /* pi */
      d += c->n_pi[0]; o += c->n_pi[1];
      for (int rep = 0; rep < 2; ++rep) { /* lam, then t */
        for (int i = 0; i < NF; ++i) {
          c->shift_src[d + i] = o + i;            /* lower thrust bounds */
          c->shift_src[d + NF + i] = o + nb1 + i; /* upper thrust bounds */
        }
        d += c->n_c[0]; o += c->n_c[1];
      }
    }
  }
  for (int a = 0; a < 2; ++a) {
    c->mem[5 + a] = zalloc(d_ocp_qp_ipm_ws_memsize(c->sdim, &c->arg[a]));
    d_ocp_qp_ipm_ws_create(c->sdim, &c->arg[a], &c->ws[a], c->mem[5 + a]);
  }
  for (int i = 0; i < N_OUT; ++i) c->out[i] = (double *)zalloc(sizeof(double) * OUT_SIZE[i]);
  for (int i = 0; i < N_OUT; ++i) c->fun_res[i] = c->out[i];
  for (int i = 0; i < (c->cond ? 12 : 7); ++i)
    if (!c->mem[i]) { mpc_free(c); return NULL; }

  /* the structure, set once: which entries are bounded, which constraints are soft, the
     slacks' weights (exact L1 plus quadratic) and lower bounds (0) */
  int idxbu[NF], idxbx[NB], idxs[NSMAX];
  double ones[NSMAX + NF + NB], zeros[NSMAX + NF + NB], zl[NSMAX], Zl[NSMAX];
  for (int i = 0; i < NSMAX + NF + NB; ++i) { ones[i] = 1.0; zeros[i] = 0.0; }
  for (int i = 0; i < NSMAX; ++i) { zl[i] = SOFT_L1; Zl[i] = 2.0 * SOFT_L2; }
  for (int i = 0; i < NF; ++i) idxbu[i] = i;
  for (int i = 0; i < NB; ++i) idxbx[i] = BOX_IDX[i];
  for (int k = 0; k <= NS; ++k) {
    if (k < NS) {
      d_ocp_qp_set_idxbu(k, idxbu, &c->qp);
      d_ocp_qp_set_lbu_mask(k, ones, &c->qp);
      d_ocp_qp_set_ubu_mask(k, ones, &c->qp);
    }
    if (k == 0) continue;
    d_ocp_qp_set_idxbx(k, idxbx, &c->qp);
    d_ocp_qp_set_lbx_mask(k, ones, &c->qp);
    d_ocp_qp_set_ubx_mask(k, ones, &c->qp);
    int off = k < NS ? NF : 0;
    for (int i = 0; i < NB; ++i) idxs[i] = off + i;
    if (k == NS && NT) idxs[NB] = NB; /* the general row follows the NB state bounds */
    d_ocp_qp_set_idxs(k, idxs, &c->qp);
    d_ocp_qp_set_zl(k, zl, &c->qp);
    d_ocp_qp_set_zu(k, zl, &c->qp);
    d_ocp_qp_set_Zl(k, Zl, &c->qp);
    d_ocp_qp_set_Zu(k, Zl, &c->qp);
    d_ocp_qp_set_lls(k, zeros, &c->qp);
    d_ocp_qp_set_lus(k, zeros, &c->qp);
    d_ocp_qp_set_lls_mask(k, ones, &c->qp);
    d_ocp_qp_set_lus_mask(k, ones, &c->qp);
  }
  if (NT) { /* the terminal row h + C dx <= s: no lower bound */
    d_ocp_qp_set_lg(NS, zeros, &c->qp);
    d_ocp_qp_set_lg_mask(NS, zeros, &c->qp);
    d_ocp_qp_set_ug_mask(NS, ones, &c->qp);
  }
  return c;
}

/* the warm start's complementarity pairs recentred: where lam t < mu, the smaller of the two is
   raised so that lam t = mu (HPIPM's own warm start instead raises both to at least 0.1, which
   for the slacks' bounds, whose multipliers are about the L1 weight, means lam t ~ 100) */
static void recentre(ctx_t *c, double mu) {
  for (int k = 0; k <= NS; ++k) {
    double *lam = c->sol.lam[k].pa, *t = c->sol.t[k].pa;
    for (int i = 0; i < c->n_c[k]; ++i) {
      if (!(lam[i] > 0)) lam[i] = 0;
      if (!(t[i] > 0)) t[i] = 0;
      if (lam[i] * t[i] >= mu) continue;
      if (lam[i] >= t[i]) t[i] = lam[i] > 0 ? mu / lam[i] : sqrt(mu);
      else lam[i] = mu / t[i];
    }
  }
}

/* HPIPM's warm start (every multiplier and slack raised to at least 0.1), except that a pair whose
   smaller member was below 0.1 is raised only up to a product of cap: for the slacks' lower
   bounds, whose multipliers are about the L1 weight (1e3), HPIPM's rule gives products of about
   100, a barrier parameter of about 40 to start from */
static void clip_cap(ctx_t *c, double cap) {
  const double thr = 0.1;
  for (int k = 0; k <= NS; ++k) {
    double *lam = c->sol.lam[k].pa, *t = c->sol.t[k].pa;
    for (int i = 0; i < c->n_c[k]; ++i) {
      double l0 = lam[i] > 0 ? lam[i] : 0, t0 = t[i] > 0 ? t[i] : 0;
      double l = fmax(l0, thr), tt = fmax(t0, thr);
      if (l * tt > cap) {
        if (t0 < thr) tt = fmax(t0, cap / l);
        else if (l0 < thr) l = fmax(l0, cap / tt);
      }
      lam[i] = l;
      t[i] = tt;
    }
  }
}

/* the constraint slacks t of the warm start made those of the new QP (set_qp's numbers) at the
   primal start, the iterate (step 0) with the warm start's soft slacks sl, su: t = distance of the
   iterate to each bound, plus the soft slack where there is one.  The multipliers stay.  Without
   this, t is the last QP's: off by the change of the bounds relative to the iterate (up to the
   thrust range after the shift), which blocks the first interior-point steps.  Layout of lam and t
   per stage: [lb (thrusts, states), lg, ub (thrusts, states), ug, ls, us]. */
static void consistent_t(ctx_t *c) {
  double **o = c->out;
  for (int k = 0; k <= NS; ++k) {
    int nu = k < NS ? NF : 0, nx = k == 0 ? 0 : NXS, nbx = k == 0 ? 0 : NB, ng = k == NS ? NT : 0;
    int nb = nu + nbx, ns = k == 0 ? 0 : NB + (k == NS ? NT : 0);
    double *t = c->sol.t[k].pa, *ux = c->sol.ux[k].pa;
    const double *sl = ux + nu + nx, *su = ux + nu + nx + ns;
    for (int i = 0; i < nu; ++i) {
      t[i] = -o[O_lbu][k * NF + i];
      t[nb + ng + i] = o[O_ubu][k * NF + i];
    }
    for (int j = 0; j < nbx; ++j) {
      t[nu + j] = -o[O_lbx][(k - 1) * NB + j] + sl[j];
      t[nb + ng + nu + j] = o[O_ubx][(k - 1) * NB + j] + su[j];
    }
    if (ng) t[2 * nb + ng] = o[O_ug][0] + su[NB]; /* the terminal row h + C dx <= s */
    for (int j = 0; j < ns; ++j) {
      t[2 * (nb + ng) + j] = sl[j];
      t[2 * (nb + ng) + ns + j] = su[j];
    }
  }
}

/* the dynamics multipliers of the warm start made consistent with the new QP and the warm
   start's bound multipliers: the adjoint recursion that zeroes the states' stationarity rows at
   the primal start (step 0), pi_{N-1} = q_N + C' lam_ug + sum (lam_ub - lam_lb) e_j and
   pi_{k-1} = q_k + A_k' pi_k + sum (lam_ub - lam_lb) e_j (HPIPM's signs: the rows are
   Q x + q + A' pi_k - pi_{k-1} + lam_ub - lam_lb).  The last QP's pi belong to another
   linearisation: with them the first interior-point steps are blocked by the stationarity
   residual. */
static void consistent_pi(ctx_t *c) {
  double **o = c->out, g[NXS], next[NXS];
  for (int k = NS; k >= 1; --k) {
    int nu = k < NS ? NF : 0, nb = nu + NB, ng = k == NS ? NT : 0;
    const double *lam = c->sol.lam[k].pa;
    for (int i = 0; i < NXS; ++i) g[i] = o[O_q][(k - 1) * NXS + i];
    for (int j = 0; j < NB; ++j) g[BOX_IDX[j]] += lam[nb + ng + nu + j] - lam[nu + j];
    if (ng) for (int i = 0; i < NXS; ++i) g[i] += o[O_C][i] * (lam[2 * nb + ng] - lam[nb]);
    if (k < NS) { /* + A_k' pi_k */
      const double *A = o[O_A] + (k - 1) * NXS * NXS;
      for (int j = 0; j < NXS; ++j)
        for (int i = 0; i < NXS; ++i) g[j] += A[i + NXS * j] * next[i];
    }
    blasfeo_pack_dvec(NXS, g, 1, c->sol.pi + (k - 1), 0);
    memcpy(next, g, sizeof(next));
  }
}

/* the QP at the iterate c->w (delta form): the numbers only */
static void set_qp(ctx_t *c, const double *p) {
  c->fun_arg[0] = c->w;
  c->fun_arg[1] = p;
  QP_FUN(c->fun_arg, c->fun_res, c->fun_iw, c->fun_w, 0);
  double **o = c->out;
  for (int k = 0; k < NS; ++k) {
    d_ocp_qp_set_B(k, o[O_B] + k * NXS * NF, &c->qp);
    d_ocp_qp_set_b(k, o[O_b] + k * NXS, &c->qp);
    d_ocp_qp_set_R(k, o[O_R] + k * NF * NF, &c->qp);
    d_ocp_qp_set_r(k, o[O_r] + k * NF, &c->qp);
    d_ocp_qp_set_lbu(k, o[O_lbu] + k * NF, &c->qp);
    d_ocp_qp_set_ubu(k, o[O_ubu] + k * NF, &c->qp);
    if (k > 0) d_ocp_qp_set_A(k, o[O_A] + (k - 1) * NXS * NXS, &c->qp);
  }
  for (int k = 1; k <= NS; ++k) {
    d_ocp_qp_set_Q(k, o[O_Q] + (k - 1) * NXS * NXS, &c->qp);
    d_ocp_qp_set_q(k, o[O_q] + (k - 1) * NXS, &c->qp);
    d_ocp_qp_set_lbx(k, o[O_lbx] + (k - 1) * NB, &c->qp);
    d_ocp_qp_set_ubx(k, o[O_ubx] + (k - 1) * NB, &c->qp);
  }
  if (NT) {
    d_ocp_qp_set_C(NS, o[O_C], &c->qp);
    d_ocp_qp_set_ug(NS, o[O_ug], &c->qp);
  }
}

/* the QP's step: c->dw (states and thrusts; x_0 pinned to the measured state), the new slacks
   written into c->w; returns the step's largest entry */
static double direction(ctx_t *c, const double *p) {
  double v[NXS + NF + NSMAX], vu[NSMAX], step = 0.0;
  memset(c->dw, 0, sizeof(double) * NWV);
  for (int i = 0; i < NXS; ++i) c->w[X_W[i]] = p[i];
  for (int k = 0; k < NS; ++k) {
    d_ocp_qp_sol_get_u(k, &c->sol, v);
    for (int i = 0; i < NF; ++i) { c->dw[F_W[k * NF + i]] = v[i]; step = fmax(step, fabs(v[i])); }
  }
  for (int k = 1; k <= NS; ++k) {
    d_ocp_qp_sol_get_x(k, &c->sol, v);
    for (int i = 0; i < NXS; ++i) { c->dw[X_W[k * NXS + i]] = v[i]; step = fmax(step, fabs(v[i])); }
    d_ocp_qp_sol_get_sl(k, &c->sol, v);
    d_ocp_qp_sol_get_su(k, &c->sol, vu);
    for (int j = 0; j < NB; ++j) c->w[SB_W[(k - 1) * NB + j]] = v[j] + vu[j];
    if (k == NS && NT) c->w[ST_W] = v[NB] + vu[NB];
  }
  return step;
}

/* the merit's parts at w: cost with the slacks at their optimal values, sum of |gaps|, slacks */
static void merit(ctx_t *c, const double *w, const double *p) {
  c->m_arg[0] = w;
  c->m_arg[1] = p;
  c->m_res[0] = &c->m_J;
  c->m_res[1] = &c->m_gap;
  c->m_res[2] = c->m_s;
  MERIT_FUN(c->m_arg, c->m_res, c->m_iw, c->m_w, 0);
}

/* the largest dynamics multiplier of the QP's solution (the merit's penalty must exceed it) */
static double max_pi(ctx_t *c) {
  double v[NXS], m = 0.0;
  for (int k = 0; k < NS; ++k) {
    d_ocp_qp_sol_get_pi(k, &c->sol, v);
    for (int i = 0; i < NXS; ++i) m = fmax(m, fabs(v[i]));
  }
  return m;
}

/* c->w + alpha c->dw into c->w_try, its slacks at their optimal values (the merit's) */
static void trial(ctx_t *c, const double *p, double alpha) {
  for (int i = 0; i < NWV; ++i) c->w_try[i] = c->w[i] + alpha * c->dw[i];
  merit(c, c->w_try, p);
  for (int k = 0; k < NS; ++k)
    for (int j = 0; j < NB; ++j) c->w_try[SB_W[k * NB + j]] = c->m_s[k * NB + j];
  if (NT) c->w_try[ST_W] = c->m_s[NS * NB];
}

/* SQP iterations from w_in at the parameters p: at most max_it, stopping after the first
   step whose largest entry is at most tol (tol < 0: always max_it).  Returns 0, or the HPIPM
   status of a QP that neither mode solved (w_out then holds the last accepted iterate).  The
   first iteration takes the full step (the real-time iteration's tangential predictor); the
   later ones backtrack (1, 1/2, ... 1/64) until the exact L1 merit J + nu sum|gaps| decreases,
   nu above the largest dynamics multiplier seen in this call.
   info: [iterations, interior-point iterations, robust retries, last step, last status,
   largest interior-point count of one QP, line-search halvings].  state_in: the state_out of
   the previous sample (NULL: cold start); state_out receives this call's final QP solution. */
int mpc_step(void *ctx, const double *w_in, const double *p, double *w_out, double *info, int max_it, double tol,
             const double *state_in, double *state_out) {
  ctx_t *c = (ctx_t *)ctx;
  int status = 0, it = 0, ipm = 0, robust = 0, ipm_max = 0, halvings = 0;
  double step = 0.0, nu = 0.0;
  memcpy(c->w, w_in, sizeof(double) * NWV);
  /* the dual warm start comes only from the caller's state (state_in NULL: a cold start), so
     that a sample's result depends on its arguments alone, not on earlier calls */
  c->solved = state_in != NULL;
  if (state_in && c->shift) {
    for (int i = 0; i < c->n_state; ++i) c->shifted[i] = state_in[c->shift_src[i]];
    load_state(c, c->shifted);
  } else if (state_in) load_state(c, state_in);
  else d_ocp_qp_sol_set_zero(c->ssol);
  while (it < max_it) {
    set_qp(c, p);
    int st = 0, n = 0;
    if (c->cond) d_part_cond_qp_cond(&c->qp, &c->qp2, &c->pc_arg, &c->pc_ws);
    if (c->warm && c->solved && c->cond) { /* the same on the condensed QP's stages */
      for (int k = 0; k <= c->nst; ++k) blasfeo_dvecse(c->sdim->nu[k] + c->sdim->nx[k], 0.0, c->ssol->ux + k, 0);
    } else if (c->warm && c->solved) { /* the primal step starts at 0 (the iterate), the duals where the last QP ended */
      double z[NXS + NF] = {0};
      for (int k = 0; k <= NS; ++k) {
        if (k < NS) d_ocp_qp_sol_set_u(k, z, &c->sol);
        if (k > 0) d_ocp_qp_sol_set_x(k, z, &c->sol);
      }
    }
    int ws0 = c->warm && c->solved ? c->warm : 0; /* cold until a QP of this call or the caller's state */
    if (ws0 && c->warm_t) consistent_t(c);
    if (ws0 && c->warm_pi) consistent_pi(c);
    if (ws0 && c->warm_mu > 0) { recentre(c, c->warm_mu); ws0 = 3; }
    else if (ws0 && c->warm_cap > 0) { clip_cap(c, c->warm_cap); ws0 = 3; }
    d_ocp_qp_ipm_arg_set_warm_start(&ws0, &c->arg[0]);
    d_ocp_qp_ipm_solve(c->sqp, c->ssol, &c->arg[0], &c->ws[0]);
    d_ocp_qp_ipm_get_status(&c->ws[0], &st);
    d_ocp_qp_ipm_get_iter(&c->ws[0], &n);
    ipm += n;
    ipm_max = n > ipm_max ? n : ipm_max;
    if (st != 0) { /* not solved to tolerance: once more in HPIPM's robust mode */
      ++robust;
      d_ocp_qp_ipm_solve(c->sqp, c->ssol, &c->arg[1], &c->ws[1]);
      d_ocp_qp_ipm_get_status(&c->ws[1], &st);
      d_ocp_qp_ipm_get_iter(&c->ws[1], &n);
      ipm += n;
      ipm_max = n > ipm_max ? n : ipm_max;
    }
    c->solved = st == 0;
    if (st != 0) { status = st; break; }
    if (c->cond) d_part_cond_qp_expand_sol(&c->qp, &c->sol2, &c->sol, &c->pc_arg, &c->pc_ws);
    double full = direction(c, p), alpha = 1.0;
    if (!isfinite(full)) { status = 3; break; }
    if (it > 0) {
      nu = fmax(nu, 1.1 * max_pi(c));
      merit(c, c->w, p);
      double m0 = c->m_J + nu * c->m_gap;
      for (int h = 0; h < 6; ++h) {
        trial(c, p, alpha);
        if (c->m_J + nu * c->m_gap < m0) break;
        alpha *= 0.5;
        ++halvings;
      }
      memcpy(c->w, c->w_try, sizeof(double) * NWV);
    } else {
      for (int i = 0; i < NWV; ++i) c->w[i] += c->dw[i];
    }
    ++it;
    step = alpha * full;
    if (tol >= 0 && step <= tol) break;
  }
  memcpy(w_out, c->w, sizeof(double) * NWV);
  if (state_out) save_state(c, state_out);
  info[0] = it; info[1] = ipm; info[2] = robust; info[3] = step; info[4] = status; info[5] = ipm_max; info[6] = halvings;
  return status;
}

/* the convergence statistics of the last QP solved in the configured mode (HPIPM's stat array,
   stat_m entries per iteration, iterations 0 .. iter): copies at most n numbers, returns stat_m */
int mpc_last_stat(void *ctx, double *out, int n, int *iters) {
  ctx_t *c = (ctx_t *)ctx;
  double *stat = NULL;
  int m = 0, it = 0;
  d_ocp_qp_ipm_get_stat(&c->ws[0], &stat);
  d_ocp_qp_ipm_get_stat_m(&c->ws[0], &m);
  d_ocp_qp_ipm_get_iter(&c->ws[0], &it);
  int rows = (it < c->ws[0].stat_max ? it : c->ws[0].stat_max) + 1;
  int tot = m * rows;
  it = rows - 1;
  for (int i = 0; i < tot && i < n; ++i) out[i] = stat[i];
  *iters = it;
  return m;
}

/* a diagnostic: the stationarity residual of the last configured-mode solve's last residual
   computation (per stage of the solved QP, the condensed one with condensing, [u, x, sl, su];
   with iter_max = 0 that of the start), n_ux[k] entries per stage; returns the entries written */
int mpc_res_g(void *ctx, double *out) {
  ctx_t *c = (ctx_t *)ctx;
  int off = 0;
  for (int k = 0; k <= c->nst; ++k) {
    blasfeo_unpack_dvec(c->n_ux[k], c->ws[0].res->res_g + k, 0, out + off, 1);
    off += c->n_ux[k];
  }
  return off;
}
