/* The master's communication steps in C (orchestrator/engine/steploop.py builds and loads it).

   The same loop as Master._loop in orchestrator/engine/master.py, over the plan that
   Master._compile built: per component, in stepping order, its input sets (values gathered
   from the value tables into a buffer, one fmi2Set<Type> call), fmi2DoStep(t_k, h) and its
   output gets (one fmi2Get<Type> call writing straight into a run of a value table); then
   the recording row. Gauss-Seidel gets each component's outputs right after its step,
   Jacobi after every component stepped.

   Doubles are only moved, never computed, except the communication points
   t_k = t0 + k h and t_k+1 = t0 + (k + 1) h, evaluated as Python evaluates them (an int64
   converted to double, one product, one sum; built with -ffp-contract=off so that no fused
   multiply-add changes them), so a run is bit-identical to the Python loop.

   A status > 1 (fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending) stops the loop: the caller
   gets the steps completed and which component, call and status failed; the value tables
   hold what they held at that moment in the Python loop.

   phri_csv_rows, at the end, writes recorded rows as CSV text: the bytes of
   recording.csv_text (each double by "%.17g", NaN as an empty field), in the C locale.

   phri_first_nonfinite finds the first NaN or infinite value of recorded columns (the
   master's check of the rows it recorded, recording.first_nonfinite). */

#define _POSIX_C_SOURCE 200809L /* newlocale, uselocale */

#include <locale.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#if defined(__APPLE__)
#include <xlocale.h>
#endif

typedef void (*fmi_fn)(void); /* any FMI function; cast to its own type to be called */
typedef int (*set_real_fn)(void *c, const unsigned *vr, size_t n, const double *v);
typedef int (*set_int_fn)(void *c, const unsigned *vr, size_t n, const int *v);
typedef int (*get_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*get_int_fn)(void *c, const unsigned *vr, size_t n, int *v);
typedef int (*do_step_fn)(void *c, double t, double h, int no_set_prior_state);

/* One fmi2Get<Type> or fmi2Set<Type> call of a component. */
typedef struct {
    fmi_fn fn;           /* the FMU's function */
    int32_t real;        /* 1: fmi2Real values (table R), 0: fmi2Integer/fmi2Boolean (table I) */
    int32_t n;           /* number of values */
    const unsigned *vrs; /* their value references */
    void *buf;           /* gets: the run of the table they go to; sets: the input buffer */
    const int64_t *src;  /* sets: buf[j] = table[src[j]] */
} transfer;

typedef struct {
    void *component;
    fmi_fn do_step;
    int32_t n_sets, n_gets;
    const transfer *sets, *gets;
} component;

typedef struct {
    int32_t n_components; /* in stepping order */
    int32_t jacobi;
    const component *components;
    double t0, h;
    const double *R;   /* the value tables */
    const int32_t *I;
    /* the recording: row k+1 = t_k+1, R[rec_real[...]], I[rec_int[...]] */
    double *data;
    int64_t n_columns;
    int32_t n_rec_real, n_rec_int;
    const int64_t *rec_real, *rec_int;
    double *rows;      /* if not NULL: set to k + 2 after step k (rows recorded so far) */
    int64_t row0;      /* the row data[0] holds: 0 for a whole table, the first row of a chunk */
} plan;

/* Where a run stopped: component index (stepping order), phase, transfer index, status. */
typedef struct {
    int32_t component;
    int32_t phase;     /* 0 a set, 1 fmi2DoStep, 2 a get */
    int32_t index;     /* the set or get within the component */
    int32_t status;
} failure;

enum { PHASE_SET = 0, PHASE_STEP = 1, PHASE_GET = 2 };

static int set_inputs(const plan *p, const component *c, int32_t *which) {
    for (int32_t s = 0; s < c->n_sets; s++) {
        const transfer *x = &c->sets[s];
        int status;
        if (x->real) {
            double *buf = x->buf;
            for (int32_t j = 0; j < x->n; j++) buf[j] = p->R[x->src[j]];
            status = ((set_real_fn)x->fn)(c->component, x->vrs, (size_t)x->n, buf);
        } else {
            int *buf = x->buf;
            for (int32_t j = 0; j < x->n; j++) buf[j] = p->I[x->src[j]];
            status = ((set_int_fn)x->fn)(c->component, x->vrs, (size_t)x->n, buf);
        }
        if (status > 1) { *which = s; return status; }
    }
    return 0;
}

static int get_outputs(const component *c, int32_t *which) {
    for (int32_t g = 0; g < c->n_gets; g++) {
        const transfer *x = &c->gets[g];
        int status = x->real
            ? ((get_real_fn)x->fn)(c->component, x->vrs, (size_t)x->n, x->buf)
            : ((get_int_fn)x->fn)(c->component, x->vrs, (size_t)x->n, x->buf);
        if (status > 1) { *which = g; return status; }
    }
    return 0;
}

static int64_t fail(failure *f, int64_t done, int32_t comp, int32_t phase, int32_t index,
                    int status) {
    f->component = comp;
    f->phase = phase;
    f->index = index;
    f->status = status;
    return done;
}

/* Steps k0 .. k1-1; returns the number of steps completed (k1 - k0 unless one failed, then
   *f says where). */
int64_t phri_steploop_run(const plan *p, int64_t k0, int64_t k1, failure *f) {
    f->status = 0;
    for (int64_t k = k0; k < k1; k++) {
        const double t = p->t0 + (double)k * p->h;  /* drift-free: never a running sum */
        const double t1 = p->t0 + (double)(k + 1) * p->h;
        int status;
        int32_t which = 0;
        for (int32_t i = 0; i < p->n_components; i++) {
            const component *c = &p->components[i];
            if ((status = set_inputs(p, c, &which)) > 1)
                return fail(f, k - k0, i, PHASE_SET, which, status);
            if ((status = ((do_step_fn)c->do_step)(c->component, t, p->h, 1)) > 1)
                return fail(f, k - k0, i, PHASE_STEP, 0, status);
            if (!p->jacobi && (status = get_outputs(c, &which)) > 1)
                return fail(f, k - k0, i, PHASE_GET, which, status);
        }
        if (p->jacobi) {
            for (int32_t i = 0; i < p->n_components; i++)
                if ((status = get_outputs(&p->components[i], &which)) > 1)
                    return fail(f, k - k0, i, PHASE_GET, which, status);
        }
        double *row = p->data + (k + 1 - p->row0) * p->n_columns;
        row[0] = t1;
        for (int32_t j = 0; j < p->n_rec_real; j++) row[1 + j] = p->R[p->rec_real[j]];
        for (int32_t j = 0; j < p->n_rec_int; j++)
            row[1 + p->n_rec_real + j] = (double)p->I[p->rec_int[j]];
        if (p->rows) *p->rows = (double)(k + 2);
    }
    return k1 - k0;
}

/* Room one field takes at most: "%.17g" of a double is at most 24 characters
   ("-2.2250738585072014e-308"), then a separator. */
#define CSV_FIELD_MAX 32

static const uint64_t POW10[20] = {
    1ull, 10ull, 100ull, 1000ull, 10000ull, 100000ull, 1000000ull, 10000000ull,
    100000000ull, 1000000000ull, 10000000000ull, 100000000000ull, 1000000000000ull,
    10000000000000ull, 100000000000000ull, 1000000000000000ull, 10000000000000000ull,
    100000000000000000ull, 1000000000000000000ull, 10000000000000000000ull};

/* "00" .. "99" */
static const char DIGIT_PAIRS[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* The n decimal digits of v (v < 10^n, n even, n <= 8) into out, leading zeros kept. */
static void digits_u32(uint32_t v, int n, char *out) {
    for (int i = n - 2; i >= 0; i -= 2) {
        memcpy(out + i, DIGIT_PAIRS + 2 * (v % 100), 2);
        v /= 100;
    }
}

#if defined(__SIZEOF_INT128__)
__extension__ typedef unsigned __int128 u128;

/* 5^0 .. 5^27, the powers of 5 below 2^64 */
static const uint64_t POW5[28] = {
    1ull, 5ull, 25ull, 125ull, 625ull, 3125ull, 15625ull, 78125ull, 390625ull, 1953125ull,
    9765625ull, 48828125ull, 244140625ull, 1220703125ull, 6103515625ull, 30517578125ull,
    152587890625ull, 762939453125ull, 3814697265625ull, 19073486328125ull,
    95367431640625ull, 476837158203125ull, 2384185791015625ull, 11920928955078125ull,
    59604644775390625ull, 298023223876953125ull, 1490116119384765625ull,
    7450580596923828125ull};

/* 10^q as a 128-bit integer, q <= 38. */
static u128 pow10_128(int q) {
    u128 r = 1;
    while (q >= 19) { r *= POW10[19]; q -= 19; }
    return r * POW10[q];
}

static int bit_length(u128 x) {
    uint64_t hi = (uint64_t)(x >> 64), lo = (uint64_t)x;
    return hi ? 128 - __builtin_clzll(hi) : lo ? 64 - __builtin_clzll(lo) : 0;
}

/* The 17 significant digits of m * 2^e (m < 2^53, not 0) rounded to nearest, ties to
   even: *digits in [10^16, 10^17) and *exp10 with m 2^e ~ digits 10^(exp10 - 16). Exact
   128-bit integer arithmetic; returns 0 (then snprintf formats) where that does not fit,
   outside about 1e-16 to 1.7e38. */
static int digits17(uint64_t m, int e, uint64_t *digits, int *exp10) {
    int msb = 63 - __builtin_clzll(m) + e;  /* 2^msb <= m 2^e < 2^(msb+1) */
    int k = (msb * 78913) >> 18;            /* floor(msb log10 2): k or one less */
    for (int attempt = 0; attempt < 2; attempt++, k++) {
        int p = 16 - k;                     /* digits = m 2^e 10^p, rounded */
        u128 q, num, den;
        if (p >= 0) {
            if (p > 32) return 0;
            u128 five = p <= 27 ? (u128)POW5[p] : (u128)POW5[27] * POW5[p - 27];  /* 5^p */
            num = (u128)m * five;           /* < 2^53 5^32 < 2^128 */
            int shift = p + e;              /* m 2^e 10^p = num 2^shift */
            if (shift >= 0) {
                if (bit_length(num) + shift > 127) return 0;
                q = num << shift;
                den = 1;
                num = 0;                    /* no remainder */
            } else {
                if (-shift >= 128) return 0;
                den = (u128)1 << -shift;
                q = num >> -shift;
                num = num & (den - 1);      /* the remainder */
            }
        } else {
            int qexp = -p;
            if (qexp > 38 || e > 74 || e < 0) return 0;
            u128 v = (u128)m << e;          /* m 2^e exactly, an integer */
            den = pow10_128(qexp);
            q = v / den;
            num = v % den;
        }
        if (q >= POW10[17]) continue;       /* k was one too small */
        if (q < POW10[16]) return 0;        /* cannot happen: k is never too large */
        /* round: remainder num of den */
        if (den > 1) {
            u128 half = den >> 1;           /* den is even: a power of 2 or of 10 */
            if (num > half || (num == half && (q & 1))) q++;
        }
        if (q == POW10[17]) { q = POW10[16]; k++; }
        *digits = (uint64_t)q;
        *exp10 = k;
        return 1;
    }
    return 0;
}

#endif

/* One double as "%.17g" writes it (finite, not NaN), into out; returns its length. */
static int format_17g(double v, char *out, size_t room) {
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    int neg = (int)(bits >> 63);
    int biased = (int)((bits >> 52) & 0x7ff);
    uint64_t m = bits & ((1ull << 52) - 1);
    if (biased == 0x7ff) return snprintf(out, room, "%.17g", v);  /* infinities */
    if (biased == 0 && m == 0) {
        if (neg) { out[0] = '-'; out[1] = '0'; return 2; }
        out[0] = '0';
        return 1;
    }
    int e;
    if (biased == 0) e = -1074;             /* subnormal */
    else { m |= 1ull << 52; e = biased - 1075; }
    uint64_t d;
    int x;
#if defined(__SIZEOF_INT128__)
    if (!digits17(m, e, &d, &x)) return snprintf(out, room, "%.17g", v);
#else
    return snprintf(out, room, "%.17g", v);
#endif
    char dig[17];                            /* d < 10^17: 1 + 8 + 8 digits */
    const uint64_t high = d / 100000000ull;  /* < 10^9 */
    dig[0] = (char)('0' + high / 100000000ull);
    digits_u32((uint32_t)(high % 100000000ull), 8, dig + 1);
    digits_u32((uint32_t)(d % 100000000ull), 8, dig + 9);
    int n = 17;
    while (n > 1 && dig[n - 1] == '0') n--;  /* %g drops trailing zeros */
    int pos = 0;
    if (neg) out[pos++] = '-';
    if (x < -4 || x >= 17) {                 /* d.ddde+XX */
        out[pos++] = dig[0];
        if (n > 1) {
            out[pos++] = '.';
            for (int i = 1; i < n; i++) out[pos++] = dig[i];
        }
        out[pos++] = 'e';
        out[pos++] = x < 0 ? '-' : '+';
        int ax = x < 0 ? -x : x;
        if (ax >= 100) { out[pos++] = (char)('0' + ax / 100); ax %= 100; }
        out[pos++] = (char)('0' + ax / 10);
        out[pos++] = (char)('0' + ax % 10);
    } else if (x >= 0) {                     /* ddd.ddd */
        for (int i = 0; i <= x; i++) out[pos++] = i < n ? dig[i] : '0';
        if (n > x + 1) {
            out[pos++] = '.';
            for (int i = x + 1; i < n; i++) out[pos++] = dig[i];
        }
    } else {                                 /* 0.000ddd */
        out[pos++] = '0';
        out[pos++] = '.';
        for (int i = 0; i < -x - 1; i++) out[pos++] = '0';
        for (int i = 0; i < n; i++) out[pos++] = dig[i];
    }
    return pos;
}

/* The rows rows[0 .. n_rows-1] of data (width doubles to a row), each as one CSV line:
   the values of the storage columns perm[0 .. width-1] in that order, each as Python's
   "%.17g" writes it (17 significant digits, correctly rounded, ties to even; trailing
   zeros dropped; an exponent from 1e17 and below 1e-4), NaN as an empty field, fields
   joined by ",", each line ended by "\n". The digits come from exact integer arithmetic
   (format_17g); outside its range from snprintf in the C locale, whatever the process's
   locale. Writes into out (cap bytes); returns the bytes written, or -1 if cap is too
   small (callers give n_rows * (width * CSV_FIELD_MAX + 1)). */
int64_t phri_csv_rows(const double *data, int64_t width, const int64_t *perm,
                      const int64_t *rows, int64_t n_rows, char *out, int64_t cap) {
    locale_t c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
    locale_t previous = c_locale ? uselocale(c_locale) : (locale_t)0;
    int64_t pos = 0;
    for (int64_t r = 0; r < n_rows && pos >= 0; r++) {
        const double *row = data + rows[r] * width;
        for (int64_t j = 0; j < width; j++) {
            if (cap - pos < CSV_FIELD_MAX) {
                pos = -1;
                break;
            }
            if (j) out[pos++] = ',';
            const double v = row[perm[j]];
            if (v == v) pos += format_17g(v, out + pos, (size_t)(cap - pos));
        }
        if (pos >= 0) {
            if (cap - pos < 1) pos = -1;
            else out[pos++] = '\n';
        }
    }
    if (c_locale) {
        uselocale(previous);
        freelocale(c_locale);
    }
    return pos;
}

/* For each of the n_cols columns cols of the rows lo .. hi - 1 of a table of width
   doubles a row: the first row (counted from lo) whose value is NaN or infinite, or -1,
   into first. One pass over the rows' values, every column, looks for any such value
   (the usual answer: none); only then each column asked for is searched. */
void phri_first_nonfinite(const double *data, int64_t width, int64_t lo, int64_t hi,
                          const int64_t *cols, int64_t n_cols, int64_t *first) {
    const uint64_t exponent = 0x7ff0000000000000u; /* all ones: inf or NaN */
    const double *block = data + lo * width;
    const int64_t n = (hi - lo) * width;
    /* (bits & exponent) + 2^52 reaches the sign bit exactly when the exponent is all
       ones: no compare in the loop, so the compiler can vectorise it */
    const uint64_t one = (uint64_t)1 << 52;
    uint64_t any = 0, any1 = 0, any2 = 0, any3 = 0; /* four chains: no wait on one */
    int64_t i = 0;
    for (; i + 4 <= n; i += 4) {
        uint64_t b[4];
        memcpy(b, block + i, sizeof b);
        any |= (b[0] & exponent) + one;
        any1 |= (b[1] & exponent) + one;
        any2 |= (b[2] & exponent) + one;
        any3 |= (b[3] & exponent) + one;
    }
    for (; i < n; i++) {
        uint64_t bits;
        memcpy(&bits, block + i, sizeof bits);
        any |= (bits & exponent) + one;
    }
    any = (any | any1 | any2 | any3) >> 63;
    for (int64_t c = 0; c < n_cols; c++) {
        first[c] = -1;
        if (!any) continue;
        for (int64_t r = lo; r < hi; r++) {
            uint64_t bits;
            memcpy(&bits, data + r * width + cols[c], sizeof bits);
            if ((bits & exponent) == exponent) {
                first[c] = r - lo;
                break;
            }
        }
    }
}
