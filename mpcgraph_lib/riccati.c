/* The RTI step of mpcgraph in C (see riccati.py): the CasADi-generated linearisation, scattered
   into the stage blocks of the optimal-control QP, solved by a Riccati-based primal-dual
   interior-point method (Mehrotra predictor-corrector, infeasible start).  riccati.py prepends
   the generated linearisation LIN and the scatter tables. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Riccati-based primal-dual interior-point method (Mehrotra predictor-corrector) for the
   optimal-control QP of one RTI step.  Included after the scatter tables and the sizes (NS,
   NUMAX inputs and NGMAX general rows per stage at most, ...). */
#define NX 6
#define NZMAX (NX + NUMAX)
#define NRMAX (2 * NGMAX + 2 * NUMAX)

typedef struct {
  /* stage data (col-major pointers into buf) */
  int nu, nz, ngen, nbox;
  double H[NZMAX * NZMAX];   /* cost Hessian [Q S'; S R], col-major, nz x nz */
  double h[NZMAX];
  double M[NX * NZMAX];      /* [A B] col-major, NX x nz */
  double Dg[NGMAX * 2][NZMAX]; double bg[NGMAX * 2];  /* general rows: d = Dg z - bg >= 0 */
  int bi[NUMAX * 2]; double bsg[NUMAX * 2]; double bb[NUMAX * 2];  /* box rows: d = sg z[bi] - bb >= 0 */
  /* iterates */
  double z[NZMAX], dz[NZMAX];
  double s[NRMAX], lam[NRMAX], ds[NRMAX], dl[NRMAX], rp[NRMAX], W[NRMAX], e[NRMAX], dsa[NRMAX], dla[NRMAX];
  double base[NZMAX];
  /* factorisation */
  double bdyn[NX]; double c[NX]; double Pn[NX * NX];
  double Hs[NZMAX * NZMAX]; double L[NUMAX * NUMAX]; double K[NUMAX * NX]; double kff[NUMAX];
} stage_t;

typedef struct { stage_t st[NS + 1]; int nrow_total; double x0[NX]; double c0[NX]; } ipm_t;

static inline int nrows(const stage_t *S) { return S->ngen + S->nbox; }

/* row j's value d_j(z) */
static inline double row_val(const stage_t *S, int j, const double *z) {
  if (j < S->ngen) { double v = -S->bg[j]; for (int i = 0; i < S->nz; ++i) v += S->Dg[j][i] * z[i]; return v; }
  j -= S->ngen; return S->bsg[j] * z[S->bi[j]] - S->bb[j];
}

/* backward Riccati recursion and forward pass for the Newton direction dz; fact = 1 also
   factorises (Hs, L, K, P), fact = 0 reuses the factorisation (corrector step) */
static void riccati(ipm_t *P, int fact) {
  double Pm[NX * NX], p[NX];
  stage_t *T = &P->st[NS];
  /* terminal stage (no inequality rows): P = Q_N, p = gbar_N */
  for (int i = 0; i < NX; ++i) p[i] = T->base[i];
  if (fact) for (int i = 0; i < NX * NX; ++i) Pm[i] = T->H[(i % NX) + T->nz * (i / NX)];
  for (int k = NS - 1; k >= 0; --k) {
    stage_t *S = &P->st[k]; int nz = S->nz, nu = S->nu;
    double gs[NZMAX];
    for (int i = 0; i < nz; ++i) gs[i] = S->base[i];
    for (int j = 0; j < S->ngen; ++j) { double ej = S->e[j]; if (ej != 0.0) for (int i = 0; i < nz; ++i) gs[i] += S->Dg[j][i] * ej; }
    for (int j = 0; j < S->nbox; ++j) gs[S->bi[j]] += S->bsg[j] * S->e[S->ngen + j];
    if (fact) for (int i = 0; i < NX * NX; ++i) S->Pn[i] = Pm[i];
    /* gs += M' (p + P_{k+1} c_k) */
    { double t[NX];
      for (int r = 0; r < NX; ++r) { double v = p[r]; for (int q = 0; q < NX; ++q) v += S->Pn[r + NX * q] * S->c[q]; t[r] = v; }
      for (int c = 0; c < nz; ++c) { double v = 0; for (int r = 0; r < NX; ++r) v += S->M[r + NX * c] * t[r]; gs[c] += v; } }
    if (fact) {
      double PM[NX * NZMAX];
      for (int c = 0; c < nz; ++c) for (int r = 0; r < NX; ++r) { double v = 0; for (int q = 0; q < NX; ++q) v += Pm[r + NX * q] * S->M[q + NX * c]; PM[r + NX * c] = v; }
      for (int c = 0; c < nz; ++c) for (int r = c; r < nz; ++r) {
        double v = S->H[r + nz * c];
        for (int q = 0; q < NX; ++q) v += S->M[q + NX * r] * PM[q + NX * c];
        for (int j = 0; j < S->ngen; ++j) v += S->W[j] * S->Dg[j][r] * S->Dg[j][c];
        S->Hs[r + nz * c] = v; S->Hs[c + nz * r] = v;
      }
      for (int j = 0; j < S->nbox; ++j) { int i = S->bi[j]; S->Hs[i + nz * i] += S->W[S->ngen + j]; }
      /* Cholesky of Huu (lower) */
      for (int c = 0; c < nu; ++c) for (int r = c; r < nu; ++r) S->L[r + nu * c] = S->Hs[(NX + r) + nz * (NX + c)];
      for (int c = 0; c < nu; ++c) {
        double d = S->L[c + nu * c];
        for (int q = 0; q < c; ++q) d -= S->L[c + nu * q] * S->L[c + nu * q];
        d = d > 1e-14 ? sqrt(d) : 1e-7;
        S->L[c + nu * c] = d;
        for (int r = c + 1; r < nu; ++r) { double v = S->L[r + nu * c]; for (int q = 0; q < c; ++q) v -= S->L[r + nu * q] * S->L[c + nu * q]; S->L[r + nu * c] = v / d; }
      }
      /* K = -Huu^{-1} Hux  (nu x NX) */
      for (int col = 0; col < NX; ++col) {
        double y[NUMAX];
        for (int r = 0; r < nu; ++r) { double v = S->Hs[(NX + r) + nz * col]; for (int q = 0; q < r; ++q) v -= S->L[r + nu * q] * y[q]; y[r] = v / S->L[r + nu * r]; }
        for (int r = nu - 1; r >= 0; --r) { double v = y[r]; for (int q = r + 1; q < nu; ++q) v -= S->L[q + nu * r] * y[q]; y[r] = v / S->L[r + nu * r]; }
        for (int r = 0; r < nu; ++r) S->K[r + nu * col] = -y[r];
      }
      /* P = Hxx + Hxu K */
      for (int c = 0; c < NX; ++c) for (int r = 0; r < NX; ++r) {
        double v = S->Hs[r + nz * c];
        for (int q = 0; q < nu; ++q) v += S->Hs[r + nz * (NX + q)] * S->K[q + nu * c];
        Pm[r + NX * c] = v;
      }
      /* symmetrise */
      for (int c = 0; c < NX; ++c) for (int r = c + 1; r < NX; ++r) { double v = 0.5 * (Pm[r + NX * c] + Pm[c + NX * r]); Pm[r + NX * c] = v; Pm[c + NX * r] = v; }
    }
    /* kff = -Huu^{-1} gs_u ; p = gs_x + K' gs_u */
    {
      double y[NUMAX];
      for (int r = 0; r < nu; ++r) { double v = gs[NX + r]; for (int q = 0; q < r; ++q) v -= S->L[r + nu * q] * y[q]; y[r] = v / S->L[r + nu * r]; }
      for (int r = nu - 1; r >= 0; --r) { double v = y[r]; for (int q = r + 1; q < nu; ++q) v -= S->L[q + nu * r] * y[q]; y[r] = v / S->L[r + nu * r]; }
      for (int r = 0; r < nu; ++r) S->kff[r] = -y[r];
      for (int c = 0; c < NX; ++c) { double v = gs[c]; for (int q = 0; q < nu; ++q) v += S->K[q + nu * c] * gs[NX + q]; p[c] = v; }
    }
  }
  /* forward */
  double dx[NX]; for (int i = 0; i < NX; ++i) dx[i] = P->c0[i];
  for (int k = 0; k < NS; ++k) {
    stage_t *S = &P->st[k]; int nu = S->nu, nz = S->nz;
    for (int i = 0; i < NX; ++i) S->dz[i] = dx[i];
    for (int r = 0; r < nu; ++r) { double v = S->kff[r]; for (int c = 0; c < NX; ++c) v += S->K[r + nu * c] * dx[c]; S->dz[NX + r] = v; }
    for (int r = 0; r < NX; ++r) { double v = 0; for (int c = 0; c < nz; ++c) v += S->M[r + NX * c] * S->dz[c]; dx[r] = v + S->c[r]; }
  }
  for (int i = 0; i < NX; ++i) P->st[NS].dz[i] = dx[i];
}

/* slack and multiplier steps: ds = D dz + rp, dl = -(rc + lam ds) / s */
static void recover(ipm_t *P, double sigma_mu, int corr) {
  for (int k = 0; k < NS; ++k) {
    stage_t *S = &P->st[k];
    for (int j = 0; j < nrows(S); ++j) {
      double Ddz;
      if (j < S->ngen) { Ddz = 0; for (int i = 0; i < S->nz; ++i) Ddz += S->Dg[j][i] * S->dz[i]; }
      else { int b = j - S->ngen; Ddz = S->bsg[b] * S->dz[S->bi[b]]; }
      double ds = Ddz + S->rp[j];
      double rc = S->s[j] * S->lam[j] + (corr ? S->dsa[j] * S->dla[j] - sigma_mu : 0.0);
      S->ds[j] = ds; S->dl[j] = -(rc + S->lam[j] * ds) / S->s[j];
    }
  }
}

static double max_step(ipm_t *P) {
  double a = 1.0;
  for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k];
    for (int j = 0; j < nrows(S); ++j) {
      if (S->ds[j] < 0) { double t = -S->s[j] / S->ds[j]; if (t < a) a = t; }
      if (S->dl[j] < 0) { double t = -S->lam[j] / S->dl[j]; if (t < a) a = t; }
    } }
  return a;
}

/* solve from z = 0 (the current iterate of the NLP); returns 0 when converged (complementarity
   and primal residual below tol, stationarity below IPM_DUAL_TOL), 1 otherwise; res = stationarity left by the last step, primal residual, mean complementarity */
static int ipm_solve(ipm_t *P, int iter_max, double tol, int *iters, double *res) {
  int m = P->nrow_total;
  /* initial point: s = max(d, 1), lam = 1 */
  for (int k = 0; k <= NS; ++k) for (int i = 0; i < P->st[k].nz; ++i) P->st[k].z[i] = 0.0;
  for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k];
    for (int j = 0; j < nrows(S); ++j) { double d = row_val(S, j, S->z); S->s[j] = d > 1.0 ? d : 1.0; S->lam[j] = 1.0;
    } }
  int it, status = 1; double rd = 0, mu = 0, rpm = 0;
  for (it = 0; it < iter_max; ++it) {
    mu = 0; rpm = 0;
    for (int i = 0; i < NX; ++i) { P->c0[i] = P->x0[i] - P->st[0].z[i]; if (fabs(P->c0[i]) > rpm) rpm = fabs(P->c0[i]); }
    for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k];
      for (int r = 0; r < NX; ++r) { double v = S->bdyn[r] - P->st[k + 1].z[r]; for (int q = 0; q < S->nz; ++q) v += S->M[r + NX * q] * S->z[q]; S->c[r] = v; if (fabs(v) > rpm) rpm = fabs(v); } }
    for (int k = 0; k <= NS; ++k) { stage_t *S = &P->st[k];
      /* base = H z + h */
      for (int r = 0; r < S->nz; ++r) { double v = S->h[r]; for (int c = 0; c < S->nz; ++c) v += S->H[r + S->nz * c] * S->z[c]; S->base[r] = v; }
      for (int j = 0; j < nrows(S); ++j) {
        S->rp[j] = row_val(S, j, S->z) - S->s[j];
        if (fabs(S->rp[j]) > rpm) rpm = fabs(S->rp[j]);
        S->W[j] = S->lam[j] / S->s[j];
        mu += S->s[j] * S->lam[j];
      } }
    mu /= (m > 0 ? m : 1);
    if (it > 0 && mu < tol && rpm < tol && rd < IPM_DUAL_TOL) { status = 0; break; }
    if (!isfinite(mu) || mu < 1e-14) break;  /* no progress left (or a breakdown): not converged */
    /* predictor (affine scaling): e = W rp */
    for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k]; for (int j = 0; j < nrows(S); ++j) S->e[j] = S->W[j] * S->rp[j]; }
    riccati(P, 1);
    recover(P, 0.0, 0);
    double aa = max_step(P), mua = 0;
    for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k];
      for (int j = 0; j < nrows(S); ++j) { mua += (S->s[j] + aa * S->ds[j]) * (S->lam[j] + aa * S->dl[j]); S->dsa[j] = S->ds[j]; S->dla[j] = S->dl[j]; } }
    mua /= (m > 0 ? m : 1);
    double sig = mua / mu; sig = sig * sig * sig; if (sig > 1) sig = 1;
    /* corrector: rc = s lam + dsa dla - sig mu; e = W rp + rc/s - lam */
    for (int k = 0; k < NS; ++k) { stage_t *S = &P->st[k];
      for (int j = 0; j < nrows(S); ++j) S->e[j] = S->W[j] * S->rp[j] + (S->dsa[j] * S->dla[j] - sig * mu) / S->s[j]; }
    riccati(P, 0);
    recover(P, sig * mu, 1);
    double a = max_step(P); a = 0.995 * a; if (a > 1) a = 1;
    /* stationarity left by a partial step: (1 - a) |H dz - D' dl| */
    rd = 0;
    for (int k = 0; k <= NS; ++k) { stage_t *S = &P->st[k];
      double v[NZMAX];
      for (int r = 0; r < S->nz; ++r) { double t = 0; for (int c = 0; c < S->nz; ++c) t += S->H[r + S->nz * c] * S->dz[c]; v[r] = t; }
      for (int j = 0; j < S->ngen; ++j) for (int i = 0; i < S->nz; ++i) v[i] -= S->Dg[j][i] * S->dl[j];
      for (int j = 0; j < S->nbox; ++j) v[S->bi[j]] -= S->bsg[j] * S->dl[S->ngen + j];
      for (int r = 0; r < S->nz; ++r) if (fabs(v[r]) > rd) rd = fabs(v[r]);
      for (int i = 0; i < S->nz; ++i) S->z[i] += a * S->dz[i];
      for (int j = 0; j < nrows(S); ++j) { S->s[j] += a * S->ds[j]; S->lam[j] += a * S->dl[j]; }
    }
    rd *= (1 - a);
  }
  *iters = it; res[0] = rd; res[1] = rpm; res[2] = mu;
  return status;
}

typedef struct {
  ipm_t ipm;
  double buf[NBUF];
  const double *arg_[3]; double *res_[4];
  double H[NNZH], grad[NW], g[NG], J[NNZA];
  long long int *iw; double *lw;
} rti_ctx;

void *rti_create(void) {
  rti_ctx *c = calloc(1, sizeof(rti_ctx));
  long long int sz_arg, sz_res, sz_iw, sz_w; LIN_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
  c->iw = malloc(sizeof(long long int) * (sz_iw + 1)); c->lw = malloc(sizeof(double) * (sz_w + 1));
  memcpy(c->buf, BUF0, sizeof(double) * NBUF);
  int tot = 0;
  for (int k = 0; k <= NS; ++k) {
    stage_t *S = &c->ipm.st[k]; S->nu = NU[k]; S->nz = NX + NU[k];
    int ng = 0; for (int i = 0; i < NGS[k]; ++i) { ng += BUF0[OFF_lgm[k] + i] != 0.0; ng += BUF0[OFF_ugm[k] + i] != 0.0; }
    int nb = 0; for (int i = 0; i < NU[k]; ++i) { nb += BUF0[OFF_lbum[k] + i] != 0.0; nb += BUF0[OFF_ubum[k] + i] != 0.0; }
    S->ngen = ng; S->nbox = nb; tot += ng + nb;
  }
  c->ipm.nrow_total = tot;
  return c;
}

static void fill(rti_ctx *c) {
  const double *B = c->buf;
  for (int k = 0; k <= NS; ++k) {
    stage_t *S = &c->ipm.st[k]; int nu = S->nu, nz = S->nz;
    const double *Q = B + OFF_Q[k], *Sm = B + OFF_S[k], *R = B + OFF_R[k];
    for (int cc = 0; cc < nz; ++cc) for (int r = 0; r < nz; ++r) {
      double v;
      if (r < NX && cc < NX) v = Q[r + NX * cc];
      else if (r >= NX && cc < NX) v = Sm[(r - NX) + nu * cc];
      else if (r < NX) v = Sm[(cc - NX) + nu * r];
      else v = R[(r - NX) + nu * (cc - NX)];
      S->H[r + nz * cc] = v;
    }
    for (int i = 0; i < NX; ++i) S->h[i] = B[OFF_q[k] + i];
    for (int i = 0; i < nu; ++i) S->h[NX + i] = B[OFF_r[k] + i];
    if (k < NS) {
      for (int cc = 0; cc < NX; ++cc) for (int r = 0; r < NX; ++r) S->M[r + NX * cc] = B[OFF_A[k] + r + NX * cc];
      for (int cc = 0; cc < nu; ++cc) for (int r = 0; r < NX; ++r) S->M[r + NX * (NX + cc)] = B[OFF_B[k] + r + NX * cc];
    }
    int j = 0, ngk = NGS[k];
    for (int i = 0; i < ngk; ++i) {
      double sg[2] = {1.0, -1.0}; double bd[2] = {B[OFF_lg[k] + i], -B[OFF_ug[k] + i]}; double mk[2] = {B[OFF_lgm[k] + i], B[OFF_ugm[k] + i]};
      for (int t = 0; t < 2; ++t) if (mk[t] != 0.0) {
        for (int q = 0; q < NX; ++q) S->Dg[j][q] = sg[t] * B[OFF_C[k] + i + ngk * q];
        for (int q = 0; q < nu; ++q) S->Dg[j][NX + q] = sg[t] * B[OFF_D[k] + i + ngk * q];
        S->bg[j] = bd[t]; ++j;
      }
    }
    j = 0;
    for (int i = 0; i < nu; ++i) {
      if (B[OFF_lbum[k] + i] != 0.0) { S->bi[j] = NX + i; S->bsg[j] = 1.0; S->bb[j] = B[OFF_lbu[k] + i]; ++j; }
      if (B[OFF_ubum[k] + i] != 0.0) { S->bi[j] = NX + i; S->bsg[j] = -1.0; S->bb[j] = -B[OFF_ubu[k] + i]; ++j; }
    }
  }
  for (int k = 0; k < NS; ++k) for (int r = 0; r < NX; ++r) c->ipm.st[k].bdyn[r] = B[OFF_b[k] + r];
  for (int i = 0; i < NX; ++i) c->ipm.x0[i] = B[OFF_LBX + i];
}

/* one SQP step: out = w + dw; info = status, iterations, residuals (see ipm_solve) */
int rti_step(void *ctx, const double *w, const double *p, double *out, double *info) {
  rti_ctx *c = ctx; double *B = c->buf;
  c->arg_[0] = w; c->arg_[1] = p; c->res_[0] = c->H; c->res_[1] = c->grad; c->res_[2] = c->g; c->res_[3] = c->J;
  LIN(c->arg_, c->res_, c->iw, c->lw, 0);
  for (int i = 0; i < NNZH; ++i) if (H_DST[i] >= 0) B[H_DST[i]] = c->H[i];
  for (int i = 0; i < NW; ++i) B[GR_DST[i]] = c->grad[i];
  for (int i = 0; i < NNZA; ++i) if (A_DST[i] >= 0) B[A_DST[i]] = A_SGN[i] * c->J[i];
  for (int i = 0; i < NG; ++i) {
    double gi = c->g[i];
    if (G_KIND[i] <= 1) B[G_DST[i]] = -gi;
    else { B[G_DST[i]] = isinf(LBG[i]) ? 0.0 : LBG[i] - gi; B[G_DST2[i]] = isinf(UBG[i]) ? 0.0 : UBG[i] - gi; }
  }
  for (int i = 0; i < NUW; ++i) { int j = U_W[i]; B[U_LB[i]] = isinf(LBW[j]) ? 0.0 : LBW[j] - w[j]; B[U_UB[i]] = isinf(UBW[j]) ? 0.0 : UBW[j] - w[j]; }
  fill(c);
  int iters; double res[3];
  int status = ipm_solve(&c->ipm, IPM_ITER_MAX, IPM_TOL, &iters, res);
  info[0] = status; info[1] = iters; info[2] = res[0]; info[3] = res[1]; info[4] = res[2]; info[5] = 0;
  memcpy(out, w, sizeof(double) * NW);
  int iu = 0;
  for (int k = 0; k <= NS; ++k) {
    stage_t *S = &c->ipm.st[k];
    for (int i = 0; i < NX; ++i) out[X_W[6 * k + i]] += S->z[i];
    for (int i = 0; i < S->nu; ++i) { out[U_W[iu]] += S->z[NX + i]; ++iu; }
  }
  return status;
}

void rti_free(void *ctx) {
  rti_ctx *c = ctx;
  if (!c) return;
  free(c->iw); free(c->lw); free(c);
}
