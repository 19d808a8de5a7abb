/* The QP step on a given active set by a sparse LDL' factorisation (emato_sumo.planning.solver.kkt_step).

   The same step, checks and next marks as emato_sumo.planning.solver.active_set_step (whose module
   docstring states the method), computed from the symmetric form of the active set's KKT
   system: the rows and columns of the held variables and of the released constraints become
   identity rows and columns (their values, the bounds and zero multipliers, move to the
   right-hand side), the rest is [H A'; A 0] on the free variables and held constraints. That
   matrix is symmetric and indefinite; regularised by +delta on the free variables' and -delta
   on the held constraints' diagonal it is factorised without pivoting (L D L', in the order a
   minimum-degree analysis gave once per problem), and iterative refinement against the
   unregularised matrix removes the regularisation's error. The residual test of the step
   (against the unregularised matrix) is the judge: a factorisation that went wrong (a tiny
   pivot) fails it and the step is not accepted.

   kkt_step takes the step on the caller's marked set; kkt_solve solves the whole QP from it by
   a primal-dual homotopy of such steps (see there).

   Per step, the matrix is assembled as its non-zeros (the held variables' and released rows'
   zeros left out) and factorised along each row's reach in the elimination tree, found once
   in kkt_new: the operations of the plain up-looking factorisation in the same order, so the
   same bits, in 0.84-0.87 of the time per step on EMATO-B's QPs (benchmarks/homotopy.py). Most of
   a step is the refinement: 3.6 refinement steps on average (each a solve and a residual),
   the factorisation about an eighth.

   One context per solver user holds the pattern (read-only arrays owned by the caller), the
   caller's buffers (read and written in place) and the workspace. */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Refinement stops at this share of the acceptance test's residual tolerance: steps within
   4e-11 (relative) of qrqp's on the closed-loop QPs of benchmarks/qp_solvers.py, where a tenth
   left the Frenet steps 1e-8 off; one or two refinement steps. */
#define REFINED 1e-3

typedef struct {
    /* sizes: variables, constraint rows, n = nx + na, nonzeros of H and of the upper KKT */
    int nx, na, n, nnz_h, nnz_k;
    /* H (nx x nx, full symmetric) and A (na x nx) in CSC: column pointers and row indices */
    const int *h_col, *h_row, *a_col, *a_row;
    /* upper triangle of the permuted KKT matrix in CSC (column k holds rows i <= k, diagonal
       last); per entry the source value (index into h then a: < nnz_h an H value, else an A
       value; -1 none) and the unpermuted row and column */
    const int *k_col, *k_row, *k_src, *k_orow, *k_ocol;
    const int *perm; /* perm[new] = old index (0..nx-1 variables, nx.. constraint rows) */
    double delta, primal_tol, dual_tol, residual_tol;
    int refinements;
    /* caller's buffers */
    const double *h, *q, *a, *lba, *uba, *lbd, *ubd, *lam_x, *lam_a;
    double *accepted, *d, *lam_a_step, *lam_x_step, *next_x, *next_a;
    /* symbolic factorisation and workspace */
    int *parent, *lnz, *lp, *flag, *pattern, *li, *kept, *live, *row_free;
    /* the pattern of row k of L (the columns i < k where it may be non-zero), in the order the
       up-looking factorisation visits them: reach[reach_p[k] .. reach_p[k + 1]) (found once by
       kkt_new: it depends on the pattern only) */
    int *reach_p, *reach;
    /* the active set's matrix: its non-zeros above the diagonal, column by column (nz_col,
       nz_row, nz_x), and its diagonal (kd) */
    int *nz_col, *nz_row;
    double *nz_x, *kd;
    double *reg, *lx, *dg, *y, *rhs, *rhs_full, *rhs_moved, *z, *corr, *side, *bound, *ad;
    /* kkt_solve: the homotopy's point (step, A step, multipliers), the updates' and the homotopy's marks */
    double *at_d, *at_ad, *at_lam_x, *at_lam_a, *marks_x, *marks_a, *homotopy_x, *homotopy_a;
    /* kkt_solve: the homotopy's sets so far (n codes each, see set_code) and their hashes, room for set_room */
    signed char *sets;
    uint64_t *set_hash;
    int set_room;
} Kkt;

static void *alloc(size_t count, size_t size, int *ok) {
    void *p = calloc(count ? count : 1, size);
    if (!p) *ok = 0;
    return p;
}

void kkt_free(Kkt *c) {
    if (!c) return;
    int *ints[] = {c->parent, c->lnz, c->lp, c->flag, c->pattern, c->li, c->kept, c->live, c->row_free, c->reach_p, c->reach, c->nz_col, c->nz_row};
    double *doubles[] = {c->nz_x, c->kd, c->reg, c->lx, c->dg, c->y, c->rhs, c->rhs_full, c->rhs_moved, c->z, c->corr, c->side, c->bound, c->ad,
                         c->at_d, c->at_ad, c->at_lam_x, c->at_lam_a, c->marks_x, c->marks_a, c->homotopy_x, c->homotopy_a};
    for (size_t i = 0; i < sizeof ints / sizeof *ints; i++) free(ints[i]);
    for (size_t i = 0; i < sizeof doubles / sizeof *doubles; i++) free(doubles[i]);
    free(c->sets); free(c->set_hash);
    free(c);
}

/* A context, or NULL when out of memory. The arrays must outlive it. */
Kkt *kkt_new(int nx, int na, int nnz_h, int nnz_k,
             const int *h_col, const int *h_row, const int *a_col, const int *a_row,
             const int *k_col, const int *k_row, const int *k_src, const int *k_orow, const int *k_ocol, const int *perm,
             double delta, double primal_tol, double dual_tol, double residual_tol, int refinements,
             const double *h, const double *q, const double *a, const double *lba, const double *uba,
             const double *lbd, const double *ubd, const double *lam_x, const double *lam_a,
             double *accepted, double *d, double *lam_a_step, double *lam_x_step, double *next_x, double *next_a) {
    int ok = 1, n = nx + na;
    Kkt *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->nx = nx; c->na = na; c->n = n; c->nnz_h = nnz_h; c->nnz_k = nnz_k;
    c->h_col = h_col; c->h_row = h_row; c->a_col = a_col; c->a_row = a_row;
    c->k_col = k_col; c->k_row = k_row; c->k_src = k_src; c->k_orow = k_orow; c->k_ocol = k_ocol; c->perm = perm;
    c->delta = delta; c->primal_tol = primal_tol; c->dual_tol = dual_tol; c->residual_tol = residual_tol; c->refinements = refinements;
    c->h = h; c->q = q; c->a = a; c->lba = lba; c->uba = uba; c->lbd = lbd; c->ubd = ubd; c->lam_x = lam_x; c->lam_a = lam_a;
    c->accepted = accepted; c->d = d; c->lam_a_step = lam_a_step; c->lam_x_step = lam_x_step; c->next_x = next_x; c->next_a = next_a;
    c->parent = alloc(n, sizeof(int), &ok); c->lnz = alloc(n, sizeof(int), &ok); c->lp = alloc(n + 1, sizeof(int), &ok);
    c->flag = alloc(n, sizeof(int), &ok); c->pattern = alloc(n, sizeof(int), &ok); c->kept = alloc(n, sizeof(int), &ok); c->live = alloc(n, sizeof(int), &ok);
    c->reg = alloc(n, sizeof(double), &ok); c->dg = alloc(n, sizeof(double), &ok); c->y = alloc(n, sizeof(double), &ok);
    c->rhs = alloc(n, sizeof(double), &ok); c->rhs_full = alloc(n, sizeof(double), &ok); c->z = alloc(n, sizeof(double), &ok);
    c->rhs_moved = alloc(n, sizeof(double), &ok); c->corr = alloc(n, sizeof(double), &ok);
    c->side = alloc(n, sizeof(double), &ok); c->bound = alloc(n, sizeof(double), &ok);
    c->ad = alloc(na, sizeof(double), &ok); c->row_free = alloc(na, sizeof(int), &ok);
    c->at_d = alloc(nx, sizeof(double), &ok); c->at_ad = alloc(na, sizeof(double), &ok);
    c->at_lam_x = alloc(nx, sizeof(double), &ok); c->at_lam_a = alloc(na, sizeof(double), &ok);
    c->marks_x = alloc(nx, sizeof(double), &ok); c->marks_a = alloc(na, sizeof(double), &ok);
    c->homotopy_x = alloc(nx, sizeof(double), &ok); c->homotopy_a = alloc(na, sizeof(double), &ok);
    if (!ok) { kkt_free(c); return NULL; }
    /* Symbolic LDL': elimination tree and column counts of L (the pattern is fixed). */
    for (int k = 0; k < n; k++) {
        c->parent[k] = -1; c->flag[k] = k; c->lnz[k] = 0;
        for (int p = k_col[k]; p < k_col[k + 1]; p++) {
            for (int i = k_row[p]; i < k && c->flag[i] != k; i = c->parent[i]) {
                if (c->parent[i] == -1) c->parent[i] = k;
                c->lnz[i]++;
                c->flag[i] = k;
            }
        }
    }
    c->lp[0] = 0;
    for (int k = 0; k < n; k++) c->lp[k + 1] = c->lp[k] + c->lnz[k];
    c->li = alloc(c->lp[n], sizeof(int), &ok);
    c->lx = alloc(c->lp[n], sizeof(double), &ok);
    c->reach_p = alloc(n + 1, sizeof(int), &ok);
    c->nz_col = alloc(n + 1, sizeof(int), &ok); c->nz_row = alloc(nnz_k, sizeof(int), &ok);
    c->nz_x = alloc(nnz_k, sizeof(double), &ok); c->kd = alloc(n, sizeof(double), &ok);
    c->reach = alloc(c->lp[n], sizeof(int), &ok);
    if (!ok) { kkt_free(c); return NULL; }
    /* Each row's reach in the elimination tree, in topological order (Davis' ereach). */
    for (int k = 0; k < n; k++) {
        int top = n, *stack = c->pattern;
        c->flag[k] = k;
        for (int p = k_col[k]; p < k_col[k + 1]; p++) {
            int i = k_row[p], len = 0;
            for (; c->flag[i] != k; i = c->parent[i]) { stack[len++] = i; c->flag[i] = k; }
            while (len > 0) stack[--top] = stack[--len];
        }
        c->reach_p[k + 1] = c->reach_p[k] + (n - top);
        memcpy(c->reach + c->reach_p[k], stack + top, (n - top) * sizeof(int));
    }
    return c;
}

/* Numeric L D L' of the active set's matrix (Davis' up-looking algorithm on the fixed
   pattern, along each row's reach); 0 when a pivot is zero or not finite. Exact zeros are
   not stored: an identity row (live[k] = 0) has no entries in L, nor does a column it would
   only multiply by zero, so the columns hold lnz[j] <= lp[j + 1] - lp[j] entries. */
static int factorise(Kkt *c) {
    const int n = c->n, *restrict nz_col = c->nz_col, *restrict nz_row = c->nz_row;
    const int *restrict lp = c->lp, *restrict live = c->live, *restrict reach_p = c->reach_p, *restrict reach = c->reach;
    const double *restrict nz_x = c->nz_x;
    int *restrict lnz = c->lnz, *restrict li = c->li;
    double *restrict y = c->y, *restrict lx = c->lx, *restrict dg = c->dg;
    for (int k = 0; k < n; k++) {
        lnz[k] = 0;
        if (!live[k]) { dg[k] = 1.0; continue; }
        for (int q = nz_col[k]; q < nz_col[k + 1]; q++) y[nz_row[q]] += nz_x[q];
        double dk = c->kd[k] + c->reg[k];
        for (int r = reach_p[k]; r < reach_p[k + 1]; r++) {
            int i = reach[r], p = lp[i], end = lp[i] + lnz[i];
            double yi = y[i];
            y[i] = 0.0;
            if (yi == 0.0) continue;
            for (; p < end; p++) y[li[p]] -= lx[p] * yi;
            double l_ki = yi / dg[i];
            dk -= l_ki * yi;
            li[p] = k; lx[p] = l_ki; lnz[i]++;
        }
        dg[k] = dk;
        if (dk == 0.0 || !isfinite(dk)) return 0;
    }
    return 1;
}

/* x := (L D L')^-1 x, in the permuted order. */
static void ldl_solve(const Kkt *c, double *restrict x) {
    const int n = c->n, *restrict lp = c->lp, *restrict lnz = c->lnz, *restrict li = c->li;
    const double *restrict lx = c->lx, *restrict dg = c->dg;
    for (int j = 0; j < n; j++) { /* x[j] is final here: the division by the pivot follows at once */
        double xj = x[j];
        for (int p = lp[j]; p < lp[j] + lnz[j]; p++) x[li[p]] -= lx[p] * xj;
        x[j] = xj / dg[j];
    }
    for (int j = n - 1; j >= 0; j--) {
        double xj = x[j];
        for (int p = lp[j]; p < lp[j] + lnz[j]; p++) xj -= lx[p] * x[li[p]];
        x[j] = xj;
    }
}

/* res := rhs - K z with K the unregularised symmetric matrix (permuted order); its inf-norm. */
static double residual(const Kkt *c, const double *rhs, const double *restrict z, double *restrict res) {
    const int n = c->n, *restrict nz_col = c->nz_col, *restrict nz_row = c->nz_row;
    const double *restrict nz_x = c->nz_x, *restrict kd = c->kd;
    double worst = 0.0;
    memcpy(res, rhs, n * sizeof(double));
    for (int k = 0; k < n; k++) {
        double zk = z[k], sum = kd[k] * zk;
        for (int q = nz_col[k]; q < nz_col[k + 1]; q++) {
            int i = nz_row[q];
            res[i] -= nz_x[q] * zk;
            sum += nz_x[q] * z[i];
        }
        res[k] -= sum;
    }
    for (int k = 0; k < n; k++) {
        double r = fabs(res[k]);
        if (!(r <= worst)) worst = r; /* NaN propagates */
    }
    return worst;
}

/* The marks of one bound or row: active (1/0), side held (+1 upper, -1 lower, 0 both equal
   or inactive), bound held (0 when inactive). */
static int held(double lam, double low, double high, double *side, double *bound) {
    int fixed = low == high, active = lam != 0.0 || fixed;
    *side = fixed ? 0.0 : (lam > 0.0) - (lam < 0.0);
    *bound = active ? (lam > 0.0 ? high : low) : 0.0;
    return active;
}

static double next_mark(double step_lam, double wrong, double below, double above, double primal_tol, double dual_tol) {
    if (below > primal_tol) return -1.0;
    if (above > primal_tol) return 1.0;
    return wrong > dual_tol ? 0.0 : step_lam;
}

/* The step on the active set the marks mark_x, mark_a give: d, lam_a_step, lam_x_step, ad =
   A d, the next marks and the verdict (1: the QP's solution). Leaves kept, side and bound of
   that set, and row_free (rows with a free variable). */
static int step_on_set(Kkt *c, const double *mark_x, const double *mark_a) {
    int nx = c->nx, na = c->na, n = c->n;
    int *kept = c->kept; /* unpermuted: variable free / constraint held */
    double *side = c->side, *bound = c->bound, rhs_norm = 0.0;
    /* Active sets: variables, then rows (a row all of whose variables are held is released). */
    for (int i = 0; i < nx; i++) kept[i] = !held(mark_x[i], c->lbd[i], c->ubd[i], &side[i], &bound[i]);
    for (int j = 0; j < na; j++) c->ad[j] = 0.0; /* sum |a| over free variables */
    for (int i = 0; i < nx; i++)
        if (kept[i])
            for (int p = c->a_col[i]; p < c->a_col[i + 1]; p++) c->ad[c->a_row[p]] += fabs(c->a[p]);
    for (int j = 0; j < na; j++) {
        int has_free = c->row_free[j] = c->ad[j] > 0.0;
        kept[nx + j] = held(has_free ? mark_a[j] : 0.0, has_free ? c->lba[j] : -INFINITY, has_free ? c->uba[j] : INFINITY,
                            &side[nx + j], &bound[nx + j]);
    }
    /* Right-hand side of the identity-row form (unpermuted; its norm scales the residual test),
       then with the held variables' columns moved over to it, then permuted. */
    double *full = c->rhs_full, *moved = c->rhs_moved;
    for (int i = 0; i < nx; i++) full[i] = kept[i] ? -c->q[i] : bound[i];
    for (int j = 0; j < na; j++) full[nx + j] = bound[nx + j];
    for (int r = 0; r < n; r++) {
        double v = fabs(full[r]);
        if (!(v <= rhs_norm)) rhs_norm = v;
    }
    memcpy(moved, full, n * sizeof(double));
    for (int i = 0; i < nx; i++) {
        if (kept[i] || bound[i] == 0.0) continue;
        for (int p = c->h_col[i]; p < c->h_col[i + 1]; p++)
            if (kept[c->h_row[p]]) moved[c->h_row[p]] -= c->h[p] * bound[i];
        for (int p = c->a_col[i]; p < c->a_col[i + 1]; p++)
            if (kept[nx + c->a_row[p]]) moved[nx + c->a_row[p]] -= c->a[p] * bound[i];
    }
    for (int k = 0; k < n; k++) c->rhs[k] = moved[c->perm[k]];
    /* The reduced matrix (its non-zeros above the diagonal, and the diagonal: a zero entry adds
       nothing to the factorisation or the residual), and its regularisation (added to the
       pivots only). */
    c->nz_col[0] = 0;
    for (int k = 0, q = 0; k < n; k++) {
        for (int p = c->k_col[k]; p < c->k_col[k + 1]; p++) {
            int r = c->k_orow[p], col = c->k_ocol[p], src = c->k_src[p];
            double v = 0.0;
            if (kept[r] && kept[col]) {
                if (src >= 0) v = src < c->nnz_h ? c->h[src] : c->a[src - c->nnz_h];
            } else if (r == col) {
                v = 1.0;
            }
            if (p == c->k_col[k + 1] - 1) c->kd[k] = v; /* the diagonal comes last */
            else if (v != 0.0) { c->nz_row[q] = c->k_row[p]; c->nz_x[q++] = v; }
        }
        c->nz_col[k + 1] = q;
    }
    for (int k = 0; k < n; k++) {
        int o = c->perm[k];
        c->live[k] = kept[o];
        c->reg[k] = kept[o] ? (o < nx ? c->delta : -c->delta) : 0.0;
    }
    double *z = c->z, resid = INFINITY;
    if (factorise(c)) {
        double target = REFINED * c->residual_tol * (1.0 + rhs_norm);
        memcpy(z, c->rhs, n * sizeof(double));
        ldl_solve(c, z);
        resid = residual(c, c->rhs, z, c->corr);
        for (int it = 0; it < c->refinements && resid > target; it++) {
            ldl_solve(c, c->corr);
            for (int k = 0; k < n; k++) z[k] += c->corr[k];
            resid = residual(c, c->rhs, z, c->corr);
        }
    } else {
        for (int k = 0; k < n; k++) z[k] = NAN;
    }
    /* Step and multipliers, unpermuted: lam_x = -(H d + q + A' lam_a) on the held variables. */
    for (int k = 0; k < n; k++) {
        int o = c->perm[k];
        if (o < nx) c->d[o] = z[k];
        else c->lam_a_step[o - nx] = kept[o] ? z[k] : 0.0;
    }
    for (int i = 0; i < nx; i++) {
        double hd = 0.0, atl = 0.0;
        for (int p = c->h_col[i]; p < c->h_col[i + 1]; p++) hd += c->h[p] * c->d[c->h_row[p]];
        for (int p = c->a_col[i]; p < c->a_col[i + 1]; p++) atl += c->a[p] * c->lam_a_step[c->a_row[p]];
        c->lam_x_step[i] = kept[i] ? 0.0 : -(hd + c->q[i] + atl);
    }
    for (int j = 0; j < na; j++) c->ad[j] = 0.0;
    for (int i = 0; i < nx; i++)
        for (int p = c->a_col[i]; p < c->a_col[i + 1]; p++) c->ad[c->a_row[p]] += c->a[p] * c->d[i];
    /* Checks and the next marks (inactive: below/above > 0 is a violation; held: wrong > 0 is a
       multiplier of the wrong sign). */
    double primal = -INFINITY, dual = -INFINITY, total = resid;
    for (int i = 0; i < nx; i++) {
        double below = kept[i] ? c->lbd[i] - c->d[i] : 0.0, above = kept[i] ? c->d[i] - c->ubd[i] : 0.0;
        double wrong = -side[i] * c->lam_x_step[i];
        if (below > primal) primal = below;
        if (above > primal) primal = above;
        if (wrong > dual) dual = wrong;
        total += c->d[i] + c->lam_x_step[i];
        c->next_x[i] = next_mark(c->lam_x_step[i], wrong, below, above, c->primal_tol, c->dual_tol);
    }
    for (int j = 0; j < na; j++) {
        int active = kept[nx + j];
        double below = active ? 0.0 : c->lba[j] - c->ad[j], above = active ? 0.0 : c->ad[j] - c->uba[j];
        double wrong = -side[nx + j] * c->lam_a_step[j];
        if (below > primal) primal = below;
        if (above > primal) primal = above;
        if (wrong > dual) dual = wrong;
        total += c->lam_a_step[j];
        c->next_a[j] = next_mark(c->lam_a_step[j], wrong, below, above, c->primal_tol, c->dual_tol);
    }
    return isfinite(total) && primal <= c->primal_tol && dual <= c->dual_tol && resid <= c->residual_tol * (1.0 + rhs_norm);
}

/* The step on the active set the caller's marks (lam_x, lam_a) give. */
void kkt_step(Kkt *c) {
    c->accepted[0] = step_on_set(c, c->lam_x, c->lam_a);
}

/* The first point of the segment from (from) to (to) at which a value that holds its bound
   [low, high] at the start stops holding it, as a share of the segment (1 when it keeps it or
   did not hold it at the start); side: -1 the lower bound, +1 the upper. */
static double primal_block(double from, double to, double low, double high, double tol, int *side) {
    if (to < low - tol && from >= low - tol) { *side = -1; return (low - from) / (to - from); }
    if (to > high + tol && from <= high + tol) { *side = 1; return (high - from) / (to - from); }
    return 1.0;
}

/* The share of the segment at which a multiplier of the right sign for its side (strictly)
   crosses zero (1 when it does not). */
static double dual_block(double from, double to, double side, double tol) {
    if (side * from > tol && side * to < -tol) return from / (from - to);
    return 1.0;
}

/* The marks mx, ma := the next marks of the last step_on_set (the primal-dual update). */
static void take_next_marks(const Kkt *c, double *mx, double *ma) {
    memcpy(mx, c->next_x, c->nx * sizeof(double));
    memcpy(ma, c->next_a, c->na * sizeof(double));
}

/* One homotopy move from the point at_* toward the solution step_on_set just gave for the set
   the marks mx, ma give, and the change of those marks (see kkt_solve). */
static void homotopy_move(Kkt *c, double *mx, double *ma) {
    int nx = c->nx, na = c->na, block = -1, block_side = 0, s = 0;
    double ptol = c->primal_tol, dtol = c->dual_tol, sigma = 1.0;
    double *at_d = c->at_d, *at_ad = c->at_ad, *at_lx = c->at_lam_x, *at_la = c->at_lam_a;
    for (int i = 0; i < nx; i++) {
        double share = c->kept[i] ? primal_block(at_d[i], c->d[i], c->lbd[i], c->ubd[i], ptol, &s)
                                  : dual_block(at_lx[i], c->lam_x_step[i], c->side[i], dtol);
        if (share < sigma) { sigma = share; block = i; block_side = c->kept[i] ? s : 0; }
    }
    for (int j = 0; j < na; j++) {
        double share = 1.0;
        if (c->kept[nx + j]) share = dual_block(at_la[j], c->lam_a_step[j], c->side[nx + j], dtol);
        else if (c->row_free[j]) share = primal_block(at_ad[j], c->ad[j], c->lba[j], c->uba[j], ptol, &s);
        if (share < sigma) { sigma = share; block = nx + j; block_side = c->kept[nx + j] ? 0 : s; }
    }
    if (sigma < 0.0) sigma = 0.0;
    for (int i = 0; i < nx; i++) {
        at_d[i] += sigma * (c->d[i] - at_d[i]);
        at_lx[i] += sigma * (c->lam_x_step[i] - at_lx[i]);
    }
    for (int j = 0; j < na; j++) {
        at_ad[j] += sigma * (c->ad[j] - at_ad[j]);
        at_la[j] += sigma * (c->lam_a_step[j] - at_la[j]);
    }
    if (block < 0) { /* nothing blocked: the primal-dual update */
        take_next_marks(c, mx, ma);
    } else if (block < nx) { /* block_side 0: a held bound released, else a bound joins */
        mx[block] = block_side; at_lx[block] = 0.0;
    } else {
        ma[block - nx] = block_side; at_la[block - nx] = 0.0;
    }
}

/* The active set of the last step_on_set as n codes (unpermuted; 4 kept + the side held: a
   variable free or held at a side, a row released or held) into code; its FNV-1a hash. */
static uint64_t set_code(const Kkt *c, signed char *code) {
    uint64_t hash = 14695981039346656037ULL;
    for (int r = 0; r < c->n; r++) {
        code[r] = (signed char)(4 * c->kept[r] + (int)c->side[r]);
        hash = (hash ^ (uint8_t)code[r]) * 1099511628211ULL;
    }
    return hash;
}

/* Whether the set of the last step_on_set, the homotopy's visit-th (0-based), is one it has
   solved on max_visits - 1 times before; records it. 0 when max_visits < 1 or there is no
   room for the record (the homotopy then runs to its cap). */
static int set_seen_enough(Kkt *c, int visit, int max_visits) {
    if (max_visits < 1 || visit >= c->set_room) return 0;
    signed char *code = c->sets + (size_t)visit * c->n;
    uint64_t hash = c->set_hash[visit] = set_code(c, code);
    int seen = 0;
    for (int v = 0; v < visit; v++)
        if (c->set_hash[v] == hash && memcmp(c->sets + (size_t)v * c->n, code, c->n) == 0) seen++;
    return seen >= max_visits - 1;
}

/* Room for the codes of max_sets sets (kept when it cannot be had). */
static void set_room(Kkt *c, int max_sets) {
    if (max_sets <= c->set_room) return;
    signed char *sets = realloc(c->sets, (size_t)max_sets * c->n);
    if (sets) c->sets = sets;
    uint64_t *hashes = realloc(c->set_hash, (size_t)max_sets * sizeof *hashes);
    if (hashes) c->set_hash = hashes;
    if (sets && hashes) c->set_room = max_sets;
}

static int step_is_finite(const Kkt *c) {
    for (int i = 0; i < c->nx; i++)
        if (!isfinite(c->d[i])) return 0;
    return 1;
}

/* The QP's solution from the current iterate (d = 0, the multipliers lam_x, lam_a, the active
   set they mark): the step on that set and at most max_updates primal-dual updates of it (as
   step_on_set's next marks give them), then a primal-dual homotopy from the iterate. Each
   homotopy step solves on the current set and moves along the segment from the current point
   to that solution until a free value reaches a bound it held (that bound joins the set) or a
   held multiplier of the right sign reaches zero (its bound or row leaves the set), one change
   per step; where nothing blocks and the end point is not the QP's solution (a bound or row
   violated already at the start, a multiplier of the wrong sign from the start), the
   primal-dual update follows. At most max_steps homotopy steps; the first is the step on the
   iterate's set the updates start from too. The homotopy gives up early when it solves on
   the same active set (the same free variables, held bounds and sides, held rows) for the
   max_visits-th time (none when max_visits < 1): it cycles (see kkt_step.py). The outputs
   are those of kkt_step for the last set; accepted = 1 when it is the QP's solution. Returns
   the steps on sets taken. */
int kkt_solve(Kkt *c, int max_updates, int max_steps, int max_visits) {
    int nx = c->nx, na = c->na, taken = 1;
    double *mx = c->marks_x, *ma = c->marks_a, *hx = c->homotopy_x, *ha = c->homotopy_a;
    c->accepted[0] = 0.0;
    if (step_on_set(c, c->lam_x, c->lam_a)) { c->accepted[0] = 1.0; return taken; }
    if (!step_is_finite(c)) return taken;
    /* The first step is both the updates' and the homotopy's: the homotopy's first move is
       made now, from the iterate, and kept for when the updates fail. */
    memset(c->at_d, 0, nx * sizeof(double));
    memset(c->at_ad, 0, na * sizeof(double));
    memcpy(c->at_lam_x, c->lam_x, nx * sizeof(double)); memcpy(hx, c->lam_x, nx * sizeof(double));
    memcpy(c->at_lam_a, c->lam_a, na * sizeof(double)); memcpy(ha, c->lam_a, na * sizeof(double));
    homotopy_move(c, hx, ha);
    take_next_marks(c, mx, ma);
    for (int updates = 1; updates <= max_updates; updates++) {
        taken++;
        if (step_on_set(c, mx, ma)) { c->accepted[0] = 1.0; return taken; }
        if (!step_is_finite(c)) break;
        take_next_marks(c, mx, ma);
    }
    set_room(c, max_steps);
    for (int steps = 2; steps <= max_steps; steps++) {
        taken++;
        if (step_on_set(c, hx, ha)) { c->accepted[0] = 1.0; return taken; }
        if (!step_is_finite(c) || set_seen_enough(c, steps - 2, max_visits)) return taken;
        homotopy_move(c, hx, ha);
    }
    return taken;
}
