/*
 * _ffcore: the hot path of the FF planner (h_FF, helpful actions, enforced hill-climbing,
 * greedy best-first search) over a grounded STRIPS task given as int arrays.
 *
 * Why C: see tamprl/task/ff.py. In short, FF evaluates hundreds to thousands of states on
 * 20-block blocksworld and a Python h_FF costs ~1 ms each there, against a 50 ms budget;
 * no installed library offers an in-process h_FF on our grounded form. This file
 * implements exactly the algorithm of ff.py's pure-Python engine (same tie-breaking), and
 * the tests check that both engines return identical plans.
 *
 * Interface (one function):
 *   plan(n_facts, pre_off, pre, neg_off, neg, add_off, add, del_off, del,
 *        init, goal_pos, goal_neg, mode, ehc_budget)
 *     all array arguments are buffers of C int (array('i')); *_off are CSR offsets
 *     (n_ops + 1 entries). mode: 0 = EHC then GBFS, 1 = GBFS only, 2 = EHC only, plus 16
 *     for the "cover" achiever tie-break. ehc_budget: the most states EHC may evaluate
 *     before it gives up (< 0: no limit).
 *   -> (status, [op indices], expanded, evaluated, search, ehc_evaluated, ehc_end)
 *     status 0 solved, 1 initial state relaxed dead end, 2 GBFS exhausted the space,
 *     3 EHC stuck (mode 2), 4 out of memory, 5 EHC out of budget (mode 2); search 1 = EHC,
 *     2 = GBFS; ehc_evaluated: states evaluated by EHC; ehc_end: 0 EHC solved or did not
 *     run, 3 stuck, 5 out of budget.
 * The GIL is released during the search.
 *
 * Per-state cost (h_FF): the relaxed planning graph is counter-based over precomputed
 * fact -> operator adjacency (pre_of), so each operator is touched once per state, with
 * branch-free counter and level updates (add effects padded to 4 per operator when they
 * fit); the graph stops as soon as the last goal appears; the difficulty of an operator
 * is summed only for the achiever candidates of relaxed-plan extraction; and helpful
 * actions are read off the achievers of the layer-1 goals (add_of) instead of scanning
 * all operators.
 *
 * Second function, ground_reach(raw_ops, init_ids, empty): the integer part of
 * tamprl.task.grounding.ground() (relaxed reachability, fact numbering, operator atom
 * sets and the CSR arrays above); grounding.py holds the same steps in Python.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t word;

#define MAX_AGENDA_GOALS 256

typedef struct {
    int nf, no, W;
    const int *pre_off, *pre, *neg_off, *neg, *add_off, *add, *del_off, *del;
    int *pre_of_off, *pre_of, *add_of_off, *add_of, *del_of_off, *del_of;
    int *pre_cnt;
    int *zero_pre, n_zero;
    const int *goal, *gneg;
    int ng, ngn;
    unsigned char *is_goal, *is_gneg;
    /* scratch */
    int *level, *op_level, *count, *diff, *ops_now, *next, *mark, *ghead, *gnext, *tmp;
    unsigned char *in_g, *hmark, *via_goal;
    int *help, nhelp;
    long evaluated, expanded;
    int *add4; /* adds padded to 4 per operator (with fact nf), or NULL */
    int cover; /* relaxed-plan achiever tie-break: 1 = most open goals covered, 0 = first */
    int *rp0, nrp0; /* the relaxed plan's operators at layer 0 (GBFS's preferred operators) */
    long ehc_limit; /* EHC gives up when t->evaluated reaches this */
} Task;

#define TEST(s, f) (((s)[(f) >> 6] >> ((f) & 63)) & 1)
#define SET(s, f) ((s)[(f) >> 6] |= ((word)1) << ((f) & 63))
#define CLR(s, f) ((s)[(f) >> 6] &= ~(((word)1) << ((f) & 63)))

static int applicable(const Task *t, const word *s, int o) {
    for (int k = t->pre_off[o]; k < t->pre_off[o + 1]; k++)
        if (!TEST(s, t->pre[k])) return 0;
    for (int k = t->neg_off[o]; k < t->neg_off[o + 1]; k++)
        if (TEST(s, t->neg[k])) return 0;
    return 1;
}

static int neg_ok(const Task *t, const word *s, int o) {
    for (int k = t->neg_off[o]; k < t->neg_off[o + 1]; k++)
        if (TEST(s, t->neg[k])) return 0;
    return 1;
}

static void apply_op(const Task *t, const word *s, int o, word *out) {
    memcpy(out, s, sizeof(word) * t->W);
    for (int k = t->del_off[o]; k < t->del_off[o + 1]; k++) CLR(out, t->del[k]);
    for (int k = t->add_off[o]; k < t->add_off[o + 1]; k++) SET(out, t->add[k]);
}

static void isort(int *a, int n) {
    for (int i = 1; i < n; i++) {
        int x = a[i], j = i - 1;
        while (j >= 0 && a[j] > x) { a[j + 1] = a[j]; j--; }
        a[j + 1] = x;
    }
}

static int cmp_int(const void *a, const void *b) {
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

static void sort_ints(int *a, int n) {
    if (n < 32) isort(a, n);
    else qsort(a, n, sizeof(int), cmp_int);
}

/* h_FF of state s: >= 0, -1 for a relaxed dead end, -2 for a state pruned by added-goal
   deletion (via >= 0: the operator that led to s). If want_helpful, t->help[0..t->nhelp)
   holds the helpful operators in index order. t->rp0[0..t->nrp0) holds the relaxed plan's
   operators at layer 0 when h > 0. */
/* Branch-free counter updates for the facts just reached: an operator is appended to
   ops_now (and given its level when that layer is processed) exactly when its last
   precondition is reached. Returns the new length of ops_now. */
static inline int enable_ops(const int *next, int n_next, const int *pre_of_off, const int *pre_of,
                             int *count, int *ops_now, int n_ops) {
    for (int i = 0; i < n_next; i++) {
        int f = next[i];
        for (int k = pre_of_off[f]; k < pre_of_off[f + 1]; k++) {
            int o = pre_of[k];
            ops_now[n_ops] = o;
            n_ops += (--count[o] == 0);
        }
    }
    return n_ops;
}

static int hff(Task *t, const word *s, int want_helpful, int via) {
    int nf = t->nf, no = t->no, W = t->W;
    int *level = t->level, *op_level = t->op_level, *count = t->count, *diff = t->diff;
    int *ops_now = t->ops_now, *next = t->next;
    const int *pre_of_off = t->pre_of_off, *pre_of = t->pre_of;
    const int *add_off = t->add_off, *add = t->add;
    const unsigned char *is_goal = t->is_goal;
    t->evaluated++;
    t->nhelp = 0;
    memset(level, 0xff, sizeof(int) * nf);
    level[nf] = 0; /* padding fact of add4: always reached */
    memset(op_level, 0xff, sizeof(int) * no);
    memcpy(count, t->pre_cnt, sizeof(int) * no);
    int n_next = 0;
    for (int w = 0; w < W; w++) {
        word bits = s[w];
        while (bits) {
            int f = w * 64 + __builtin_ctzll(bits);
            bits &= bits - 1;
            level[f] = 0;
            next[n_next++] = f;
        }
    }
    int goals_left = 0;
    for (int i = 0; i < t->ng; i++)
        if (level[t->goal[i]] != 0) goals_left++;
    int n_ops = 0;
    for (int i = 0; i < t->n_zero; i++) ops_now[n_ops++] = t->zero_pre[i];
    n_ops = enable_ops(next, n_next, pre_of_off, pre_of, count, ops_now, n_ops);
    int lvl = 0;
    while (goals_left > 0) {
        if (n_ops == 0) return -1;
        n_next = 0;
        int nl = lvl + 1;
        int i = 0;
#define RPG_ADD(a) do { \
            int fresh = level[a] < 0; \
            level[a] = fresh ? nl : level[a]; \
            next[n_next] = (a); \
            n_next += fresh; \
            goals_left -= fresh & is_goal[a]; \
        } while (0)
        if (t->add4) { /* every operator has <= 4 adds, padded with fact nf (level 0) */
            const int *a4 = t->add4;
            for (; i < n_ops && goals_left > 0; i++) {
                int o = ops_now[i];
                op_level[o] = lvl;
                const int *q = a4 + 4 * (size_t)o;
                RPG_ADD(q[0]); RPG_ADD(q[1]); RPG_ADD(q[2]); RPG_ADD(q[3]);
            }
        } else {
            for (; i < n_ops && goals_left > 0; i++) {
                int o = ops_now[i];
                op_level[o] = lvl;
                for (int k = add_off[o]; k < add_off[o + 1]; k++) RPG_ADD(add[k]);
            }
        }
#undef RPG_ADD
        for (; i < n_ops; i++) op_level[ops_now[i]] = lvl; /* achievers of the last layer */
        lvl++;
        if (goals_left == 0) break; /* later layers are never looked at */
        n_ops = enable_ops(next, n_next, pre_of_off, pre_of, count, ops_now, 0);
    }
    /* relaxed plan extraction */
    int m = lvl;
    int *ghead = t->ghead, *gnext = t->gnext, *mark = t->mark, *tmp = t->tmp;
    unsigned char *in_g = t->in_g;
    for (int i = 0; i <= m; i++) ghead[i] = -1;
    memset(in_g, 0, nf);
    memset(mark, 0, sizeof(int) * nf);
    for (int i = 0; i < t->ng; i++) {
        int g = t->goal[i];
        if (level[g] > 0 && !in_g[g]) {
            in_g[g] = 1;
            gnext[g] = ghead[level[g]];
            ghead[level[g]] = g;
        }
    }
    unsigned char *via_goal = t->via_goal;
    if (via >= 0)
        for (int k = add_off[via]; k < add_off[via + 1]; k++)
            if (is_goal[add[k]]) via_goal[add[k]] = 1;
    int h = 0, pruned = 0;
    t->nrp0 = 0;
    for (int i = m; i >= 1 && !pruned; i--) {
        int n = 0;
        for (int g = ghead[i]; g >= 0; g = gnext[g]) tmp[n++] = g;
        sort_ints(tmp, n);
        for (int j = 0; j < n; j++) {
            int g = tmp[j];
            if (mark[g] == i || mark[g] == i + 1) continue;
            /* least difficulty first; among equals, the achiever that also adds the most
               other open goals of this layer (else an arbitrary first achiever of a shared
               subgoal inflates h and EHC takes detours) */
            int best = -1, best_d = 0, best_c = -1;
            for (int k = t->add_of_off[g]; k < t->add_of_off[g + 1]; k++) {
                int o = t->add_of[k];
                if (op_level[o] != i - 1) continue;
                int d = 0; /* difficulty: sum of the precondition levels */
                for (int q = t->pre_off[o]; q < t->pre_off[o + 1]; q++) d += level[t->pre[q]];
                diff[o] = d;
                if (best >= 0 && d > best_d) continue;
                if (!t->cover && best >= 0 && d == best_d) continue;
                int c = 0;
                if (t->cover)
                for (int q = add_off[o]; q < add_off[o + 1]; q++) {
                    int a = add[q];
                    if (in_g[a] && level[a] == i && mark[a] != i && mark[a] != i + 1) c++;
                }
                if (best < 0 || diff[o] < best_d || c > best_c) {
                    best = o;
                    best_d = diff[o];
                    best_c = c;
                }
            }
            h++;
            if (i == 1) t->rp0[t->nrp0++] = best;
            for (int k = t->pre_off[best]; k < t->pre_off[best + 1]; k++) {
                int p = t->pre[k];
                if (level[p] != 0 && mark[p] != i && !in_g[p]) {
                    in_g[p] = 1;
                    gnext[p] = ghead[level[p]];
                    ghead[level[p]] = p;
                }
            }
            for (int k = add_off[best]; k < add_off[best + 1]; k++) mark[add[k]] = i;
            if (via >= 0) { /* added goal deletion */
                for (int k = t->del_off[best]; k < t->del_off[best + 1]; k++)
                    if (via_goal[t->del[k]]) { pruned = 1; break; }
                if (pruned) break;
            }
        }
    }
    if (via >= 0)
        for (int k = add_off[via]; k < add_off[via + 1]; k++) via_goal[add[k]] = 0;
    if (pruned) return -2;
    int violated = 0;
    for (int i = 0; i < t->ngn; i++)
        if (TEST(s, t->gneg[i])) violated++;
    h += violated;
    if (want_helpful && h > 0) {
        /* applicable = enabled at layer 0 (op_level 0) and negative preconditions hold */
        int nh = 0, *help = t->help;
        unsigned char *hmark = t->hmark;
        if (m >= 1)
            for (int g = ghead[1]; g >= 0; g = gnext[g])
                for (int k = t->add_of_off[g]; k < t->add_of_off[g + 1]; k++) {
                    int o = t->add_of[k];
                    if (op_level[o] == 0 && !hmark[o] && neg_ok(t, s, o)) {
                        hmark[o] = 1;
                        help[nh++] = o;
                    }
                }
        if (violated)
            for (int i = 0; i < t->ngn; i++) {
                int f = t->gneg[i];
                if (!TEST(s, f)) continue;
                for (int k = t->del_of_off[f]; k < t->del_of_off[f + 1]; k++) {
                    int o = t->del_of[k];
                    if (op_level[o] == 0 && !hmark[o] && neg_ok(t, s, o)) {
                        hmark[o] = 1;
                        help[nh++] = o;
                    }
                }
            }
        for (int i = 0; i < nh; i++) hmark[help[i]] = 0;
        sort_ints(help, nh);
        t->nhelp = nh;
    }
    return h;
}

/* ---------------------------------------------------------------- state set */

typedef struct {
    int W;
    word *pool;
    int *parent, *op;
    long n, cap;
    int *table;
    long tcap; /* power of two */
} StateSet;

static uint64_t hash_state(const word *s, int W) {
    uint64_t h = 0x9E3779B97F4A7C15ULL;
    for (int i = 0; i < W; i++) {
        h ^= s[i] + 0x9E3779B97F4A7C15ULL + (h << 6) + (h >> 2);
        h *= 0xBF58476D1CE4E5B9ULL;
        h ^= h >> 31;
    }
    return h;
}

static int ss_init(StateSet *ss, int W) {
    ss->W = W;
    ss->n = 0;
    ss->cap = 1024;
    ss->tcap = 2048;
    ss->pool = malloc(sizeof(word) * W * ss->cap);
    ss->parent = malloc(sizeof(int) * ss->cap);
    ss->op = malloc(sizeof(int) * ss->cap);
    ss->table = malloc(sizeof(int) * ss->tcap);
    if (!ss->pool || !ss->parent || !ss->op || !ss->table) return -1;
    memset(ss->table, 0xff, sizeof(int) * ss->tcap);
    return 0;
}

static void ss_clear(StateSet *ss) {
    ss->n = 0;
    memset(ss->table, 0xff, sizeof(int) * ss->tcap);
}

static void ss_free(StateSet *ss) {
    free(ss->pool);
    free(ss->parent);
    free(ss->op);
    free(ss->table);
}

static long ss_find_slot(const StateSet *ss, const word *s) {
    long mask = ss->tcap - 1;
    long i = (long)(hash_state(s, ss->W) & (uint64_t)mask);
    while (ss->table[i] >= 0) {
        if (memcmp(ss->pool + (long)ss->table[i] * ss->W, s, sizeof(word) * ss->W) == 0) return i;
        i = (i + 1) & mask;
    }
    return i;
}

/* Insert s; returns its index, or -1 if it was present, -2 on out of memory. */
static long ss_insert(StateSet *ss, const word *s, int parent, int op) {
    long slot = ss_find_slot(ss, s);
    if (ss->table[slot] >= 0) return -1;
    if (ss->n >= ss->cap) {
        long nc = ss->cap * 2;
        word *p = realloc(ss->pool, sizeof(word) * ss->W * nc);
        if (!p) return -2;
        ss->pool = p;
        int *a = realloc(ss->parent, sizeof(int) * nc);
        if (!a) return -2;
        ss->parent = a;
        int *b = realloc(ss->op, sizeof(int) * nc);
        if (!b) return -2;
        ss->op = b;
        ss->cap = nc;
    }
    long idx = ss->n++;
    memcpy(ss->pool + idx * ss->W, s, sizeof(word) * ss->W);
    ss->parent[idx] = parent;
    ss->op[idx] = op;
    ss->table[slot] = (int)idx;
    if (ss->n * 2 > ss->tcap) {
        long ntc = ss->tcap * 2;
        int *nt = malloc(sizeof(int) * ntc);
        if (!nt) return -2;
        memset(nt, 0xff, sizeof(int) * ntc);
        free(ss->table);
        ss->table = nt;
        ss->tcap = ntc;
        for (long j = 0; j < ss->n; j++) ss->table[ss_find_slot(ss, ss->pool + j * ss->W)] = (int)j;
    }
    return idx;
}

/* ---------------------------------------------------------------- int vector */

typedef struct { int *a; long n, cap; } IVec;

static int iv_push(IVec *v, int x) {
    if (v->n >= v->cap) {
        long nc = v->cap ? v->cap * 2 : 256;
        int *p = realloc(v->a, sizeof(int) * nc);
        if (!p) return -1;
        v->a = p;
        v->cap = nc;
    }
    v->a[v->n++] = x;
    return 0;
}

/* ---------------------------------------------------------------- searches */

/* ---------------------------------------------------------------- searches */

/* EHC from cur (h = hs, its helpful actions in t->help) to h = 0 for the current goals:
   breadth-first search over helpful actions for a state with strictly smaller h, repeated.
   On success cur holds the final state. Returns 0 solved, 3 stuck (a breadth-first search
   ran out of states), 4 OOM, 5 out of budget (t->evaluated reached t->ehc_limit: a plateau
   too large to be worth searching, as on large blocksworld, where best-first search with
   preferred operators is faster by orders of magnitude). */
static int ehc(Task *t, word *cur, int hs, IVec *plan) {
    int W = t->W, no = t->no, rc = 4;
    StateSet ss;
    IVec queue = {0}, hoff = {0}, hbuf = {0}, seg = {0};
    int *helpful = malloc(sizeof(int) * (no + 1));
    word *succ = malloc(sizeof(word) * W);
    if (ss_init(&ss, W) || !helpful || !succ) goto done;
    int nh = t->nhelp;
    memcpy(helpful, t->help, sizeof(int) * nh);
    while (hs > 0) {
        ss_clear(&ss);
        queue.n = hoff.n = hbuf.n = 0;
        if (ss_insert(&ss, cur, -1, -1) < 0) goto done;
        if (iv_push(&queue, 0) || iv_push(&hoff, 0)) goto done;
        for (int i = 0; i < nh; i++) if (iv_push(&hbuf, helpful[i])) goto done;
        if (iv_push(&hoff, (int)hbuf.n)) goto done;
        long found = -1;
        int hfound = 0;
        long qi = 0;
        while (qi < queue.n && found < 0) {
            int u = queue.a[qi];
            int hb = hoff.a[2 * qi], he = hoff.a[2 * qi + 1];
            qi++;
            t->expanded++;
            for (int k = hb; k < he; k++) {
                int o = hbuf.a[k];
                apply_op(t, ss.pool + (long)u * W, o, succ);
                long v = ss_insert(&ss, succ, u, o);
                if (v == -1) continue;
                if (v == -2) goto done;
                if (t->evaluated >= t->ehc_limit) { rc = 5; goto done; }
                int hv = hff(t, succ, 1, o);
                if (hv < 0) continue;
                if (hv < hs) {
                    found = v;
                    hfound = hv;
                    break;
                }
                if (iv_push(&queue, (int)v) || iv_push(&hoff, (int)hbuf.n)) goto done;
                for (int i = 0; i < t->nhelp; i++) if (iv_push(&hbuf, t->help[i])) goto done;
                if (iv_push(&hoff, (int)hbuf.n)) goto done;
            }
        }
        if (found < 0) { rc = 3; goto done; }
        seg.n = 0;
        for (long x = found; ss.parent[x] >= 0; x = ss.parent[x])
            if (iv_push(&seg, ss.op[x])) goto done;
        for (long i = seg.n - 1; i >= 0; i--) if (iv_push(plan, seg.a[i])) goto done;
        memcpy(cur, ss.pool + found * W, sizeof(word) * W);
        hs = hfound;
        nh = t->nhelp; /* helpful actions of the state found (its hff was the last call) */
        memcpy(helpful, t->help, sizeof(int) * nh);
    }
    rc = 0;
done:
    ss_free(&ss);
    free(queue.a); free(hoff.a); free(hbuf.a); free(seg.a);
    free(helpful); free(succ);
    return rc;
}

/* An open list of (parent state, operator) entries of lazy GBFS: least h of the parent
   first, then first inserted. */
typedef struct { int h; int seq; int parent; int op; } Entry;
typedef struct { Entry *a; long n, cap; } OpenList;

static int entry_less(const Entry *a, const Entry *b) {
    return a->h < b->h || (a->h == b->h && a->seq < b->seq);
}

static int open_push(OpenList *q, Entry e) {
    if (q->n >= q->cap) {
        long nc = q->cap ? q->cap * 2 : 1024;
        Entry *p = realloc(q->a, sizeof(Entry) * nc);
        if (!p) return -1;
        q->a = p;
        q->cap = nc;
    }
    long i = q->n++;
    q->a[i] = e;
    while (i > 0) { /* sift up */
        long p = (i - 1) / 2;
        if (!entry_less(&q->a[i], &q->a[p])) break;
        Entry tmp = q->a[i]; q->a[i] = q->a[p]; q->a[p] = tmp;
        i = p;
    }
    return 0;
}

static Entry open_pop(OpenList *q) {
    Entry top = q->a[0];
    q->a[0] = q->a[--q->n];
    for (long i = 0;;) { /* sift down */
        long l = 2 * i + 1, r = l + 1, s = i;
        if (l < q->n && entry_less(&q->a[l], &q->a[s])) s = l;
        if (r < q->n && entry_less(&q->a[r], &q->a[s])) s = r;
        if (s == i) break;
        Entry tmp = q->a[i]; q->a[i] = q->a[s]; q->a[s] = tmp;
        i = s;
    }
    return top;
}

#define PREFERRED_BOOST 1000 /* as Fast Downward's lazy_greedy */

/* Lazy greedy best-first search on h_FF with preferred operators, as Fast Downward's
   lazy_greedy (lama-first without landmarks). Why this and not eager GBFS over all
   successors: on 25-block blocksworld that needed ~1.5M evaluations where this needs
   ~700. A state is generated and evaluated only when its (parent, operator) entry is
   popped, and skipped if it was reached before; its successors enter the open lists with
   its h. Two lists alternate, the less used first: every successor, and those reached by
   a preferred operator (an operator of the relaxed plan applicable in the state); each
   new lowest h makes the preferred list PREFERRED_BOOST pops cheaper. Complete: every
   successor of every reached state is queued, and dead ends (h = inf) are safe to drop.
   Returns 0 solved, 2 exhausted, 4 OOM. */
static int gbfs(Task *t, const word *init, IVec *plan) {
    int W = t->W, no = t->no, rc = 4;
    StateSet ss;
    OpenList open[2] = {{0}, {0}}; /* 0: all successors, 1: via preferred operators */
    long used[2] = {0, 0};
    IVec seg = {0};
    word *succ = malloc(sizeof(word) * W);
    unsigned char *preferred = calloc(no + 1, 1);
    if (ss_init(&ss, W) || !succ || !preferred) goto done;
    int seq = 0, best_h = -1;
    Entry e = {0, 0, -1, -1}; /* the initial state */
    t->cover = 0; /* "first" achievers: see FFPlanner */
    for (;;) {
        long v;
        if (e.parent < 0) {
            v = ss_insert(&ss, init, -1, -1);
        } else {
            apply_op(t, ss.pool + (long)e.parent * W, e.op, succ);
            v = ss_insert(&ss, succ, e.parent, e.op);
        }
        if (v == -2) goto done;
        if (v >= 0) {
            const word *s = ss.pool + v * W;
            int h = hff(t, s, 0, -1);
            if (h == 0) {
                for (long x = v; ss.parent[x] >= 0; x = ss.parent[x])
                    if (iv_push(&seg, ss.op[x])) goto done;
                for (long i = seg.n - 1; i >= 0; i--) if (iv_push(plan, seg.a[i])) goto done;
                rc = 0;
                goto done;
            }
            if (h > 0) {
                t->expanded++;
                if (best_h >= 0 && h < best_h) used[1] -= PREFERRED_BOOST;
                if (best_h < 0 || h < best_h) best_h = h;
                for (int i = 0; i < t->nrp0; i++) preferred[t->rp0[i]] = 1;
                for (int o = 0; o < no; o++) {
                    if (!applicable(t, s, o)) continue;
                    Entry c = {h, seq++, (int)v, o};
                    if (open_push(&open[0], c)) goto done;
                    if (preferred[o] && open_push(&open[1], c)) goto done;
                }
                for (int i = 0; i < t->nrp0; i++) preferred[t->rp0[i]] = 0;
            }
        }
        int q = -1;
        for (int i = 0; i < 2; i++)
            if (open[i].n > 0 && (q < 0 || used[i] < used[q])) q = i;
        if (q < 0) break;
        used[q]++;
        e = open_pop(&open[q]);
    }
    rc = 2;
done:
    ss_free(&ss);
    free(open[0].a); free(open[1].a); free(seg.a); free(succ); free(preferred);
    return rc;
}

/* ---------------------------------------------------------------- goal agenda */

/* Transpose a 64x64 bit matrix in place: rows a[0..63] (stride words apart), bit j of
   row i <-> bit i of row j (Hacker's Delight 7-3, for 64-bit words). */
static void transpose64(word *a, int stride) {
    int j = 32;
    word m = 0x00000000FFFFFFFFULL;
    for (; j != 0; j >>= 1, m ^= (m << j)) {
        for (int k = 0; k < 64; k = ((k | j) + 1) & ~j) {
            word x = a[(size_t)k * stride], y = a[(size_t)(k | j) * stride];
            word t = ((x >> j) ^ y) & m;
            a[(size_t)k * stride] = x ^ (t << j);
            a[(size_t)(k | j) * stride] = y ^ t;
        }
    }
}

/* R |= R^T over the (64 W) x (64 W) bit matrix R (row f = W words). Returns 1 if R grew. */
static int symmetrize(word *R, int W, word *blk) {
    int changed = 0;
    for (int I = 0; I < W; I++)
        for (int J = I; J < W; J++) {
            /* blk = block (J, I) transposed, to be or-ed into block (I, J), and back */
            for (int r = 0; r < 64; r++) blk[r] = R[(size_t)(J * 64 + r) * W + I];
            transpose64(blk, 1);
            for (int r = 0; r < 64; r++) {
                word *x = &R[(size_t)(I * 64 + r) * W + J];
                word nw = *x | blk[r];
                if (nw != *x) { *x = nw; changed = 1; }
            }
            if (I == J) continue;
            for (int r = 0; r < 64; r++) blk[r] = R[(size_t)(I * 64 + r) * W + J];
            transpose64(blk, 1);
            for (int r = 0; r < 64; r++) {
                word *x = &R[(size_t)(J * 64 + r) * W + I];
                word nw = *x | blk[r];
                if (nw != *x) { *x = nw; changed = 1; }
            }
        }
    return changed;
}

/* h^2 pair reachability from s0 (negative preconditions ignored): on return R[f] (W words)
   holds the facts g such that the pair {f, g} may be true together; g not in R[f] means
   f and g are mutex. The least fixpoint of the rules "an operator whose preconditions are
   pairwise compatible makes each add effect compatible with the other adds and with every
   fact compatible with all preconditions and not deleted" and symmetry is computed by
   chaotic iteration: passes over the operators that update only the rows of their add
   effects (an operator is only reprocessed when the set of facts compatible with all its
   preconditions grew), each followed by R |= R^T with blocked 64x64 bit transposes.
   R has 64 W rows (rows >= nf stay empty). */
static word *pair_reach(Task *t, const word *s0) {
    int nf = t->nf, no = t->no, W = t->W;
    size_t nrows = (size_t)W * 64;
    word *R = calloc(nrows * W, sizeof(word));
    word *last = calloc((size_t)no * W, sizeof(word));
    unsigned char *applied = calloc(no + 1, 1);
    word *ro = malloc(sizeof(word) * W);
    word *addm = malloc(sizeof(word) * W), *delm = malloc(sizeof(word) * W);
    word *diag = malloc(sizeof(word) * W);
    word blk[64];
    if (!R || !last || !applied || !ro || !addm || !delm || !diag) {
        free(R); R = NULL;
        goto out;
    }
    for (int f = 0; f < nf; f++)
        if (TEST(s0, f)) memcpy(R + (size_t)f * W, s0, sizeof(word) * W);
    int changed = 1;
    while (changed) {
        changed = 0;
        for (int o = 0; o < no; o++) {
            int pb = t->pre_off[o], pe = t->pre_off[o + 1];
            if (pb == pe) {
                memset(diag, 0, sizeof(word) * W);
                for (int f = 0; f < nf; f++)
                    if (TEST(R + (size_t)f * W, f)) SET(diag, f);
                memcpy(ro, diag, sizeof(word) * W);
            } else {
                memcpy(ro, R + (size_t)t->pre[pb] * W, sizeof(word) * W);
                for (int k = pb + 1; k < pe; k++) {
                    const word *r = R + (size_t)t->pre[k] * W;
                    for (int w = 0; w < W; w++) ro[w] &= r[w];
                }
                int ok = 1;
                for (int k = pb; k < pe && ok; k++)
                    if (!TEST(ro, t->pre[k])) ok = 0;
                if (!ok) continue;
            }
            word *lo = last + (size_t)o * W;
            int grew = !applied[o];
            for (int w = 0; w < W && !grew; w++)
                if (ro[w] & ~lo[w]) grew = 1;
            if (!grew) continue;
            applied[o] = 1;
            memcpy(lo, ro, sizeof(word) * W);
            memset(addm, 0, sizeof(word) * W);
            memset(delm, 0, sizeof(word) * W);
            for (int k = t->add_off[o]; k < t->add_off[o + 1]; k++) SET(addm, t->add[k]);
            for (int k = t->del_off[o]; k < t->del_off[o + 1]; k++) SET(delm, t->del[k]);
            for (int k = t->add_off[o]; k < t->add_off[o + 1]; k++) {
                word *ra = R + (size_t)t->add[k] * W;
                for (int w = 0; w < W; w++) {
                    word nw = ra[w] | (ro[w] & ~delm[w]) | addm[w];
                    if (nw != ra[w]) { ra[w] = nw; changed = 1; }
                }
            }
        }
        if (symmetrize(R, W, blk)) changed = 1;
    }
out:
    free(last); free(applied); free(ro); free(addm); free(delm); free(diag);
    return R;
}

/* Is fact b reachable (delete relaxation) from the fact set S using only operators that do
   not delete fact a? Uses t->count / t->level / t->next as scratch. */
static int reachable_without(Task *t, const word *S, int b, int a) {
    int nf = t->nf, no = t->no;
    int *count = t->count, *queue = t->next, *reached = t->level;
    int qn = 0;
    for (int f = 0; f < nf; f++) {
        reached[f] = TEST(S, f) ? 1 : 0;
        if (reached[f]) queue[qn++] = f;
    }
    if (reached[b]) return 1;
    /* fast path: an achiever of b that keeps a is applicable in S itself */
    for (int k = t->add_of_off[b]; k < t->add_of_off[b + 1]; k++) {
        int o = t->add_of[k], ok = 1;
        for (int q = t->del_off[o]; q < t->del_off[o + 1] && ok; q++) if (t->del[q] == a) ok = 0;
        for (int q = t->pre_off[o]; q < t->pre_off[o + 1] && ok; q++) if (!TEST(S, t->pre[q])) ok = 0;
        if (ok) return 1;
    }
    memcpy(count, t->pre_cnt, sizeof(int) * no); /* operators deleting a are excluded */
    for (int k = t->del_of_off[a]; k < t->del_of_off[a + 1]; k++) count[t->del_of[k]] = -1;
    /* operators with no preconditions fire first */
    for (int pass = 0; pass < 2; pass++) {
        for (int qi = 0; qi <= qn; qi++) {
            int *lst, ln;
            int zero_buf[1];
            (void)zero_buf;
            if (pass == 0) {
                if (qi > 0) break;
                lst = t->zero_pre; ln = t->n_zero;
            } else {
                if (qi == qn) break;
                int f = queue[qi];
                lst = t->pre_of + t->pre_of_off[f];
                ln = t->pre_of_off[f + 1] - t->pre_of_off[f];
            }
            for (int i = 0; i < ln; i++) {
                int o = lst[i];
                if (count[o] < 0) continue;
                if (pass == 1 && --count[o] != 0) continue;
                if (pass == 0 && count[o] != 0) continue;
                count[o] = -1;
                for (int k = t->add_off[o]; k < t->add_off[o + 1]; k++) {
                    int g = t->add[k];
                    if (!reached[g]) {
                        if (g == b) return 1;
                        reached[g] = 1;
                        queue[qn++] = g;
                    }
                }
            }
        }
    }
    return 0;
}

/* Goal agenda (Koehler & Hoffmann 2000, as in FF): goal B is ordered before goal A when B
   cannot be reached, under the delete relaxation and without deleting A, from the facts
   not known to be false when A has just been achieved (F_A: facts mutex with A plus the
   common deletes of A's achievers), B removed. rank[i] = number of goals strictly before
   goal i in the transitive closure; stages are the distinct ranks, ascending. Writes
   rank[0..ng). Returns 0, or -1 on out of memory. */
static int goal_agenda(Task *t, const word *s0, int *rank) {
    int ng = t->ng, W = t->W, nf = t->nf;
    word *R = pair_reach(t, s0);
    if (!R) return -1;
    unsigned char *before = calloc((size_t)ng * ng + 1, 1);
    word *S = malloc(sizeof(word) * W), *common = malloc(sizeof(word) * W);
    word *diag = calloc(W, sizeof(word));
    if (!before || !S || !common || !diag) {
        free(R); free(before); free(S); free(common); free(diag);
        return -1;
    }
    for (int f = 0; f < nf; f++)
        if (TEST(R + (size_t)f * W, f)) SET(diag, f);
    for (int i = 0; i < ng; i++) {
        int a = t->goal[i];
        /* common deletes of A's achievers (minus A) */
        int any = 0;
        for (int w = 0; w < W; w++) common[w] = 0;
        for (int k = t->add_of_off[a]; k < t->add_of_off[a + 1]; k++) {
            int o = t->add_of[k];
            word dm[W];
            memset(dm, 0, sizeof(word) * W);
            for (int q = t->del_off[o]; q < t->del_off[o + 1]; q++) SET(dm, t->del[q]);
            for (int w = 0; w < W; w++) common[w] = any ? (common[w] & dm[w]) : dm[w];
            any = 1;
        }
        const word *ra = R + (size_t)a * W;
        for (int w = 0; w < W; w++) S[w] = diag[w] & ra[w] & ~common[w];
        SET(S, a);
        for (int j = 0; j < ng; j++) {
            if (j == i) continue;
            int b = t->goal[j];
            int had = TEST(S, b);
            CLR(S, b);
            if (!reachable_without(t, S, b, a)) before[(size_t)j * ng + i] = 1;
            if (had) SET(S, b);
        }
    }
    /* transitive closure (Warshall) */
    for (int k = 0; k < ng; k++)
        for (int i = 0; i < ng; i++)
            if (before[(size_t)i * ng + k])
                for (int j = 0; j < ng; j++)
                    if (before[(size_t)k * ng + j]) before[(size_t)i * ng + j] = 1;
    for (int i = 0; i < ng; i++) {
        int r = 0;
        for (int j = 0; j < ng; j++)
            if (j != i && before[(size_t)j * ng + i] && !before[(size_t)i * ng + j]) r++;
        rank[i] = r;
    }
    free(R); free(before); free(S); free(common); free(diag);
    return 0;
}

/* ---------------------------------------------------------------- setup + Python glue */

/* ---------------------------------------------------------------- setup + Python glue */

static int build_index(int nf, int no, const int *off, const int *idx, int **out_off, int **out) {
    int *o_off = calloc(nf + 1, sizeof(int));
    int *o = malloc(sizeof(int) * (off[no] + 1));
    int *fill = calloc(nf + 1, sizeof(int));
    if (!o_off || !o || !fill) { free(o_off); free(o); free(fill); return -1; }
    for (int k = 0; k < off[no]; k++) o_off[idx[k] + 1]++;
    for (int f = 0; f < nf; f++) o_off[f + 1] += o_off[f];
    for (int op = 0; op < no; op++) /* increasing op order within each fact */
        for (int k = off[op]; k < off[op + 1]; k++) {
            int f = idx[k];
            o[o_off[f] + fill[f]++] = op;
        }
    free(fill);
    *out_off = o_off;
    *out = o;
    return 0;
}

static void set_goals(Task *t, const int *goal, int ng, int ngn) {
    t->goal = goal; t->ng = ng; t->ngn = ngn;
    memset(t->is_goal, 0, t->nf);
    for (int i = 0; i < ng; i++) t->is_goal[goal[i]] = 1;
}

static int run_search(Task *t, const int *init, int n_init, int mode, long ehc_budget, IVec *plan,
                      int *search, long *ehc_evaluated, int *ehc_end) {
    int nf = t->nf, no = t->no, W = t->W;
    int rc = 4;
    word *s0 = calloc(W, sizeof(word));
    t->is_goal = calloc(nf + 1, 1);
    t->is_gneg = calloc(nf + 1, 1);
    t->level = malloc(sizeof(int) * (nf + 1));
    t->mark = malloc(sizeof(int) * (nf + 1));
    t->gnext = malloc(sizeof(int) * (nf + 1));
    t->ghead = malloc(sizeof(int) * (nf + 2));
    t->next = malloc(sizeof(int) * (nf + 1));
    t->tmp = malloc(sizeof(int) * (nf + 1));
    t->in_g = malloc(nf + 1);
    t->via_goal = calloc(nf + 1, 1);
    t->hmark = calloc(no + 1, 1);
    t->help = malloc(sizeof(int) * (no + 1));
    t->rp0 = malloc(sizeof(int) * (nf + 1));
    t->op_level = malloc(sizeof(int) * (no + 1));
    t->count = malloc(sizeof(int) * (no + 1));
    t->pre_cnt = malloc(sizeof(int) * (no + 1));
    t->diff = malloc(sizeof(int) * (no + 1));
    t->ops_now = malloc(sizeof(int) * (no + 1));
    t->zero_pre = malloc(sizeof(int) * (no + 1));
    t->pre_of_off = t->pre_of = t->add_of_off = t->add_of = t->del_of_off = t->del_of = NULL;
    if (!s0 || !t->is_goal || !t->is_gneg || !t->level || !t->mark || !t->gnext || !t->ghead ||
        !t->next || !t->tmp || !t->in_g || !t->via_goal || !t->hmark || !t->help || !t->rp0 ||
        !t->op_level || !t->count || !t->pre_cnt || !t->diff || !t->ops_now || !t->zero_pre)
        goto done;
    if (build_index(nf, no, t->pre_off, t->pre, &t->pre_of_off, &t->pre_of)) goto done;
    if (build_index(nf, no, t->add_off, t->add, &t->add_of_off, &t->add_of)) goto done;
    if (build_index(nf, no, t->del_off, t->del, &t->del_of_off, &t->del_of)) goto done;
    t->add4 = NULL;
    {
        int maxa = 0;
        for (int o = 0; o < no; o++)
            if (t->add_off[o + 1] - t->add_off[o] > maxa) maxa = t->add_off[o + 1] - t->add_off[o];
        if (maxa <= 4 && (t->add4 = malloc(sizeof(int) * 4 * ((size_t)no + 1))) != NULL)
            for (int o = 0; o < no; o++)
                for (int j = 0; j < 4; j++) {
                    int k = t->add_off[o] + j;
                    t->add4[4 * o + j] = k < t->add_off[o + 1] ? t->add[k] : nf;
                }
    }
    t->n_zero = 0;
    for (int o = 0; o < no; o++) {
        t->pre_cnt[o] = t->pre_off[o + 1] - t->pre_off[o];
        if (t->pre_cnt[o] == 0) t->zero_pre[t->n_zero++] = o;
    }
    for (int i = 0; i < t->ngn; i++) t->is_gneg[t->gneg[i]] = 1;
    set_goals(t, t->goal, t->ng, t->ngn);
    for (int i = 0; i < n_init; i++) SET(s0, init[i]);
    *search = 0;
    int h0 = hff(t, s0, 0, -1);
    if (h0 < 0) { rc = 1; goto done; }
    if (h0 == 0) { rc = 0; *search = 1; goto done; }
    *ehc_evaluated = 0;
    *ehc_end = 0;
    if (mode != 1) {
        *search = 1;
        long ehc_start = t->evaluated;
        t->ehc_limit = ehc_budget < 0 ? LONG_MAX : ehc_start + ehc_budget;
        /* EHC through the goal agenda: stage k pursues the goals of rank <= k-th rank */
        const int *full_goal = t->goal;
        int full_ng = t->ng, full_ngn = t->ngn;
        int *rank = malloc(sizeof(int) * (full_ng + 1));
        int *sub = malloc(sizeof(int) * (full_ng + 1));
        word *cur = malloc(sizeof(word) * W);
        if (!rank || !sub || !cur) { free(rank); free(sub); free(cur); goto done; }
        memcpy(cur, s0, sizeof(word) * W);
        if (full_ng > MAX_AGENDA_GOALS || goal_agenda(t, s0, rank))
            for (int i = 0; i < full_ng; i++) rank[i] = 0;
        int r = -1;
        rc = 0;
        for (;;) {
            int nr = -1; /* next distinct rank */
            for (int i = 0; i < full_ng; i++)
                if (rank[i] > r && (nr < 0 || rank[i] < nr)) nr = rank[i];
            int last_stage = nr < 0;
            if (last_stage) {
                set_goals(t, full_goal, full_ng, full_ngn);
            } else {
                int n = 0, more = 0;
                for (int i = 0; i < full_ng; i++) if (rank[i] <= nr) sub[n++] = full_goal[i];
                for (int i = 0; i < full_ng; i++) if (rank[i] > nr) more = 1;
                if (!more) last_stage = 1;
                set_goals(t, sub, n, more ? 0 : full_ngn);
            }
            int hs = hff(t, cur, 1, -1);
            if (hs < 0) rc = 3;
            else if (hs > 0) rc = ehc(t, cur, hs, plan);
            if (rc != 0 || last_stage) break;
            r = nr;
        }
        set_goals(t, full_goal, full_ng, full_ngn);
        free(rank); free(sub); free(cur);
        *ehc_evaluated = t->evaluated - ehc_start;
        if (rc == 3 || rc == 5) *ehc_end = rc;
        if (rc == 0 || rc == 4 || mode == 2) goto done;
        plan->n = 0;
    }
    *search = 2;
    rc = gbfs(t, s0, plan);
done:
    free(s0);
    free(t->is_goal); free(t->is_gneg); free(t->level); free(t->mark); free(t->gnext);
    free(t->ghead); free(t->next); free(t->tmp); free(t->in_g); free(t->via_goal);
    free(t->hmark); free(t->help); free(t->rp0); free(t->op_level); free(t->count); free(t->pre_cnt);
    free(t->diff); free(t->ops_now); free(t->zero_pre); free(t->add4);
    free(t->pre_of_off); free(t->pre_of); free(t->add_of_off); free(t->add_of);
    free(t->del_of_off); free(t->del_of);
    return rc;
}
static int check_buf(Py_buffer *b, const char *name, Py_ssize_t min_len) {
    if (b->itemsize != sizeof(int) || b->len % sizeof(int) != 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected an array('i') buffer", name);
        return -1;
    }
    if ((Py_ssize_t)(b->len / sizeof(int)) < min_len) {
        PyErr_Format(PyExc_ValueError, "%s: too short", name);
        return -1;
    }
    return 0;
}

static PyObject *py_plan(PyObject *self, PyObject *args) {
    int nf, mode;
    long ehc_budget;
    Py_buffer b[11];
    memset(b, 0, sizeof(b));
    if (!PyArg_ParseTuple(args, "iy*y*y*y*y*y*y*y*y*y*y*il", &nf, &b[0], &b[1], &b[2], &b[3],
                          &b[4], &b[5], &b[6], &b[7], &b[8], &b[9], &b[10], &mode, &ehc_budget))
        return NULL;
    int cover = (mode >> 4) & 1;
    mode &= 15;
    PyObject *result = NULL;
    const char *names[11] = {"pre_off", "pre", "neg_off", "neg", "add_off", "add",
                             "del_off", "del", "init", "goal_pos", "goal_neg"};
    for (int i = 0; i < 11; i++)
        if (check_buf(&b[i], names[i], i % 2 == 0 && i < 8 ? 1 : 0)) goto out;
    Task t;
    memset(&t, 0, sizeof(t));
    t.nf = nf;
    t.cover = cover;
    t.no = (int)(b[0].len / sizeof(int)) - 1;
    t.W = nf / 64 + 1;
    t.pre_off = b[0].buf; t.pre = b[1].buf; t.neg_off = b[2].buf; t.neg = b[3].buf;
    t.add_off = b[4].buf; t.add = b[5].buf; t.del_off = b[6].buf; t.del = b[7].buf;
    t.goal = b[9].buf; t.ng = (int)(b[9].len / sizeof(int));
    t.gneg = b[10].buf; t.ngn = (int)(b[10].len / sizeof(int));
    const int *offs[4] = {t.pre_off, t.neg_off, t.add_off, t.del_off};
    const int *idxs[4] = {t.pre, t.neg, t.add, t.del};
    for (int j = 0; j < 4; j++) {
        if ((b[2 * j].len / sizeof(int)) != (size_t)t.no + 1 || offs[j][0] != 0 ||
            (size_t)offs[j][t.no] != b[2 * j + 1].len / sizeof(int)) {
            PyErr_Format(PyExc_ValueError, "%s: inconsistent CSR offsets", names[2 * j]);
            goto out;
        }
        for (int k = 0; k < offs[j][t.no]; k++)
            if (idxs[j][k] < 0 || idxs[j][k] >= nf) {
                PyErr_Format(PyExc_ValueError, "%s: fact index out of range", names[2 * j + 1]);
                goto out;
            }
    }
    for (int j = 8; j < 11; j++)
        for (Py_ssize_t k = 0; k < (Py_ssize_t)(b[j].len / sizeof(int)); k++) {
            int f = ((const int *)b[j].buf)[k];
            if (f < 0 || f >= nf) {
                PyErr_Format(PyExc_ValueError, "%s: fact index out of range", names[j]);
                goto out;
            }
        }
    IVec plan = {0};
    int search = 0, rc, ehc_end = 0;
    long ehc_evaluated = 0;
    Py_BEGIN_ALLOW_THREADS
    rc = run_search(&t, b[8].buf, (int)(b[8].len / sizeof(int)), mode, ehc_budget, &plan, &search,
                    &ehc_evaluated, &ehc_end);
    Py_END_ALLOW_THREADS
    PyObject *lst = PyList_New(rc == 0 ? plan.n : 0);
    if (lst && rc == 0)
        for (long i = 0; i < plan.n; i++) PyList_SET_ITEM(lst, i, PyLong_FromLong(plan.a[i]));
    free(plan.a);
    if (!lst) goto out;
    result = Py_BuildValue("(iNllili)", rc, lst, t.expanded, t.evaluated, search, ehc_evaluated,
                           ehc_end);
out:
    for (int i = 0; i < 11; i++)
        if (b[i].obj) PyBuffer_Release(&b[i]);
    return result;
}

/* ---------------------------------------------------------------- grounding helper */

/* ground_reach(raw_ops, init_ids, empty): the integer part of grounding.ground(), which
   implements exactly the same steps in Python (the fallback when this module is not built).
   raw_ops: list of tuples (head, binding, pre, neg, add, del), the last four tuples of
   raw atom ids (Python ints >= 0); init_ids: list of raw ids of the fluent initial facts.
   Relaxed reachability (counter-based, negative preconditions ignored) numbers the facts
   in the order they are reached (initial facts first, then the add effects of the
   reachable operators in queue order); then each reachable operator's atoms are mapped to
   fact numbers: negative preconditions and deletes that are never reached are dropped, an
   operator whose negative preconditions meet its preconditions is dropped, and adds are
   removed from deletes. Returns (reached raw ids in fact order, fact numbers of init_ids,
   kept operator indices, pre/neg/add/del lists of frozensets, (pre_off, pre, neg_off, neg,
   add_off, add, del_off, del) as bytes of C ints). empty: the frozenset used for every
   empty set. */

typedef struct { long long *key; int *val; long cap; } IMap;

static long imap_slot(const IMap *m, long long k) {
    uint64_t h = (uint64_t)k * 0x9E3779B97F4A7C15ULL;
    long mask = m->cap - 1;
    long i = (long)((h >> 17) & (uint64_t)mask);
    while (m->val[i] >= 0 && m->key[i] != k) i = (i + 1) & mask;
    return i;
}

static PyObject *py_ground_reach(PyObject *self, PyObject *args) {
    PyObject *raw, *init, *empty;
    if (!PyArg_ParseTuple(args, "O!O!O", &PyList_Type, &raw, &PyList_Type, &init, &empty))
        return NULL;
    Py_ssize_t nops = PyList_GET_SIZE(raw), ninit = PyList_GET_SIZE(init);
    PyObject *result = NULL, *ints = NULL;
    PyObject *lists[4] = {NULL, NULL, NULL, NULL};
    PyObject *reached_l = NULL, *init_l = NULL, *kept_l = NULL;
    /* flatten: atom raw ids -> local ids (distinct raw ids in first-seen order) */
    long total = ninit;
    for (Py_ssize_t i = 0; i < nops; i++) {
        PyObject *t = PyList_GET_ITEM(raw, i);
        if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) != 6) {
            PyErr_SetString(PyExc_TypeError, "raw_ops: expected 6-tuples");
            return NULL;
        }
        for (int j = 2; j < 6; j++) {
            PyObject *f = PyTuple_GET_ITEM(t, j);
            if (!PyTuple_Check(f)) { PyErr_SetString(PyExc_TypeError, "raw_ops: atoms must be tuples"); return NULL; }
            total += PyTuple_GET_SIZE(f);
        }
    }
    int *loc = malloc(sizeof(int) * (total + 1));           /* local id of each atom slot */
    int *off = malloc(sizeof(int) * (4 * nops + 2));         /* op i field j: off[4i+j] */
    long long *lraw = malloc(sizeof(long long) * (total + 1)); /* raw id of each local id */
    IMap m;
    m.cap = 16;
    while (m.cap < 2 * total + 2) m.cap *= 2;
    m.key = malloc(sizeof(long long) * m.cap);
    m.val = malloc(sizeof(int) * m.cap);
    int *dense = NULL, *count = NULL, *woff = NULL, *wl = NULL, *last = NULL, *queue = NULL;
    unsigned char *reachable = NULL;
    int *order = NULL, *tmp = NULL;
    int *csr_off[4] = {NULL, NULL, NULL, NULL}, *csr[4] = {NULL, NULL, NULL, NULL};
    if (!loc || !off || !lraw || !m.key || !m.val) { PyErr_NoMemory(); goto out; }
    memset(m.val, 0xff, sizeof(int) * m.cap);
    int nloc = 0;
    long pos = 0;
#define LOCAL_OF(obj, dst) do { \
        long long k_ = PyLong_AsLongLong(obj); \
        if (k_ == -1 && PyErr_Occurred()) goto out; \
        long sl_ = imap_slot(&m, k_); \
        if (m.val[sl_] < 0) { m.key[sl_] = k_; m.val[sl_] = nloc; lraw[nloc] = k_; nloc++; } \
        (dst) = m.val[sl_]; \
    } while (0)
    for (Py_ssize_t i = 0; i < ninit; i++) LOCAL_OF(PyList_GET_ITEM(init, i), loc[pos++]);
    long init_end = pos;
    for (Py_ssize_t i = 0; i < nops; i++) {
        PyObject *t = PyList_GET_ITEM(raw, i);
        for (int j = 0; j < 4; j++) {
            off[4 * i + j] = (int)pos;
            PyObject *f = PyTuple_GET_ITEM(t, 2 + j);
            for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(f); k++) LOCAL_OF(PyTuple_GET_ITEM(f, k), loc[pos++]);
        }
    }
    off[4 * nops] = (int)pos;
#undef LOCAL_OF
    dense = malloc(sizeof(int) * (nloc + 1));
    count = calloc(nops + 1, sizeof(int));
    woff = calloc(nloc + 2, sizeof(int));
    last = malloc(sizeof(int) * (nloc + 1));
    queue = malloc(sizeof(int) * (nops + 1));
    reachable = calloc(nops + 1, 1);
    order = malloc(sizeof(int) * (nloc + 1));
    tmp = malloc(sizeof(int) * (nloc + 1));
    if (!dense || !count || !woff || !last || !queue || !reachable || !order || !tmp) { PyErr_NoMemory(); goto out; }
    memset(dense, 0xff, sizeof(int) * (nloc + 1));
    int nreached = 0;
    for (long p = 0; p < init_end; p++)
        if (dense[loc[p]] < 0) { dense[loc[p]] = nreached; order[nreached++] = loc[p]; }
    /* waiting lists: ops (increasing) per unreached precondition atom, each op once */
    memset(last, 0xff, sizeof(int) * (nloc + 1));
    for (Py_ssize_t i = 0; i < nops; i++)
        for (int p = off[4 * i]; p < off[4 * i + 1]; p++) {
            int f = loc[p];
            if (dense[f] < 0 && last[f] != i) { last[f] = (int)i; woff[f + 1]++; count[i]++; }
        }
    for (int f = 0; f < nloc; f++) woff[f + 1] += woff[f];
    wl = malloc(sizeof(int) * (woff[nloc] + 1));
    if (!wl) { PyErr_NoMemory(); goto out; }
    memcpy(tmp, woff, sizeof(int) * nloc);
    memset(last, 0xff, sizeof(int) * (nloc + 1));
    int qn = 0;
    for (Py_ssize_t i = 0; i < nops; i++) {
        for (int p = off[4 * i]; p < off[4 * i + 1]; p++) {
            int f = loc[p];
            if (dense[f] < 0 && last[f] != i) { last[f] = (int)i; wl[tmp[f]++] = (int)i; }
        }
        if (count[i] == 0) queue[qn++] = (int)i;
    }
    for (int qi = 0; qi < qn; qi++) {
        int i = queue[qi];
        reachable[i] = 1;
        for (int p = off[4 * i + 2]; p < off[4 * i + 3]; p++) {
            int f = loc[p];
            if (dense[f] >= 0) continue;
            dense[f] = nreached;
            order[nreached++] = f;
            for (int k = woff[f]; k < woff[f + 1]; k++)
                if (--count[wl[k]] == 0) queue[qn++] = wl[k];
        }
    }
    /* kept operators */
    for (int j = 0; j < 4; j++) {
        csr_off[j] = malloc(sizeof(int) * (nops + 2));
        csr[j] = malloc(sizeof(int) * (pos + 1));
        lists[j] = PyList_New(0);
        if (!csr_off[j] || !csr[j] || !lists[j]) { if (!PyErr_Occurred()) PyErr_NoMemory(); goto out; }
        csr_off[j][0] = 0;
    }
    ints = PyList_New(nreached);
    kept_l = PyList_New(0);
    if (!ints || !kept_l) goto out;
    for (int f = 0; f < nreached; f++) {
        PyObject *x = PyLong_FromLong(f);
        if (!x) goto out;
        PyList_SET_ITEM(ints, f, x);
    }
    int nk = 0;
    int *mark = last; /* fact-number marks: reuse as "in the add set of this op" */
    memset(mark, 0xff, sizeof(int) * (nloc + 1));
    int *pmark = tmp; /* in the pre set of this op */
    memset(pmark, 0xff, sizeof(int) * (nloc + 1));
    for (Py_ssize_t i = 0; i < nops; i++) {
        if (!reachable[i]) continue;
        int n[4] = {0, 0, 0, 0};
        int b[4];
        for (int j = 0; j < 4; j++) b[j] = csr_off[j][nk];
        /* pre, then neg (dropped if never reached), add, del (dropped, minus adds); each
           without duplicates */
        for (int p = off[4 * i]; p < off[4 * i + 1]; p++) {
            int d = dense[loc[p]];
            if (pmark[d] == i) continue;
            pmark[d] = (int)i;
            csr[0][b[0] + n[0]++] = d;
        }
        int clash = 0;
        for (int p = off[4 * i + 1]; p < off[4 * i + 2]; p++) {
            int d = dense[loc[p]];
            if (d < 0) continue;
            if (pmark[d] == i) { clash = 1; break; }
            int dup = 0;
            for (int q = 0; q < n[1]; q++) if (csr[1][b[1] + q] == d) dup = 1;
            if (!dup) csr[1][b[1] + n[1]++] = d;
        }
        if (clash) continue;
        for (int p = off[4 * i + 2]; p < off[4 * i + 3]; p++) {
            int d = dense[loc[p]];
            if (mark[d] == i) continue;
            mark[d] = (int)i;
            csr[2][b[2] + n[2]++] = d;
        }
        for (int p = off[4 * i + 3]; p < off[4 * i + 4]; p++) {
            int d = dense[loc[p]];
            if (d < 0 || mark[d] == i) continue;
            int dup = 0;
            for (int q = 0; q < n[3]; q++) if (csr[3][b[3] + q] == d) dup = 1;
            if (!dup) csr[3][b[3] + n[3]++] = d;
        }
        for (int j = 0; j < 4; j++) {
            PyObject *fs;
            if (n[j] == 0) {
                fs = empty;
                Py_INCREF(fs);
            } else {
                fs = PyFrozenSet_New(NULL);
                if (!fs) goto out;
                for (int q = 0; q < n[j]; q++)
                    if (PySet_Add(fs, PyList_GET_ITEM(ints, csr[j][b[j] + q]))) { Py_DECREF(fs); goto out; }
            }
            int rc = PyList_Append(lists[j], fs);
            Py_DECREF(fs);
            if (rc) goto out;
            csr_off[j][nk + 1] = b[j] + n[j];
        }
        PyObject *ix = PyLong_FromSsize_t(i);
        if (!ix || PyList_Append(kept_l, ix)) { Py_XDECREF(ix); goto out; }
        Py_DECREF(ix);
        nk++;
    }
    reached_l = PyList_New(nreached);
    init_l = PyList_New(ninit);
    if (!reached_l || !init_l) goto out;
    for (int f = 0; f < nreached; f++) {
        PyObject *x = PyLong_FromLongLong(lraw[order[f]]);
        if (!x) goto out;
        PyList_SET_ITEM(reached_l, f, x);
    }
    for (long p = 0; p < init_end; p++) {
        PyObject *x = PyList_GET_ITEM(ints, dense[loc[p]]);
        Py_INCREF(x);
        PyList_SET_ITEM(init_l, p, x);
    }
    PyObject *bufs = PyTuple_New(8);
    if (!bufs) goto out;
    for (int j = 0; j < 4; j++) {
        PyObject *o1 = PyBytes_FromStringAndSize((const char *)csr_off[j], sizeof(int) * (nk + 1));
        PyObject *o2 = PyBytes_FromStringAndSize((const char *)csr[j], sizeof(int) * csr_off[j][nk]);
        if (!o1 || !o2) { Py_XDECREF(o1); Py_XDECREF(o2); Py_DECREF(bufs); goto out; }
        PyTuple_SET_ITEM(bufs, 2 * j, o1);
        PyTuple_SET_ITEM(bufs, 2 * j + 1, o2);
    }
    result = Py_BuildValue("(NNNNNNNN)", reached_l, init_l, kept_l, lists[0], lists[1], lists[2],
                           lists[3], bufs);
    reached_l = init_l = kept_l = NULL;
    lists[0] = lists[1] = lists[2] = lists[3] = NULL;
out:
    Py_XDECREF(ints); Py_XDECREF(reached_l); Py_XDECREF(init_l); Py_XDECREF(kept_l);
    for (int j = 0; j < 4; j++) { Py_XDECREF(lists[j]); free(csr_off[j]); free(csr[j]); }
    free(loc); free(off); free(lraw); free(m.key); free(m.val);
    free(dense); free(count); free(woff); free(wl); free(last); free(queue); free(reachable);
    free(order); free(tmp);
    return result;
}

static PyMethodDef methods[] = {
    {"plan", py_plan, METH_VARARGS, "FF search over a grounded task given as int arrays."},
    {"ground_reach", py_ground_reach, METH_VARARGS,
     "Relaxed reachability and fact numbering for grounding.ground() (see the C source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_ffcore",
                                    "C core of the FF planner (see tamprl/task/ff.py).", -1,
                                    methods};

PyMODINIT_FUNC PyInit__ffcore(void) { return PyModule_Create(&module); }
