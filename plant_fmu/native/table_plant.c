/* The table carried by a virtual human: see table_plant.h. Every expression below
 * is written in the operation order of its Python original (cited), because the
 * two implementations must agree to the last bit. */
#include "table_plant.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "phri_plant_generated.h"

/* -- rng.py ---------------------------------------------------------------- */

void phri_rng_seed(phri_rng *rng, uint64_t seed) { rng->state = seed; }

uint64_t phri_rng_next(phri_rng *rng)
{
    rng->state += 0x9E3779B97F4A7C15ULL; /* mod 2^64 */
    uint64_t z = rng->state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

double phri_rng_uniform(phri_rng *rng)
{
    /* ((next_u64() >> 11) + 1) * 2^-53: exact in doubles */
    return (double)((phri_rng_next(rng) >> 11) + 1) * (1.0 / 9007199254740992.0);
}

double phri_rng_normal(phri_rng *rng)
{
    double u1 = phri_rng_uniform(rng);
    double u2 = phri_rng_uniform(rng);
    /* math.sqrt(-2.0 * math.log(u1)) * math.cos(_TWO_PI * u2), _TWO_PI = 2.0 * math.pi */
    return sqrt(-2.0 * log(u1)) * cos((2.0 * 3.141592653589793) * u2);
}

/* -- scenario.py ----------------------------------------------------------- */

void phri_scenario_free(phri_scenario *s)
{
    free(s->t);
    free(s->x);
    s->t = s->x = NULL;
    s->n = 0;
}

static int scenario_alloc(phri_scenario *s, size_t n)
{
    s->t = malloc((n ? n : 1) * sizeof(double));
    s->x = malloc((n ? n : 1) * sizeof(double));
    s->n = n;
    if (!s->t || !s->x) {
        phri_scenario_free(s);
        return -1;
    }
    return 0;
}

int phri_scenario_copy(const phri_scenario *from, phri_scenario *to)
{
    if (scenario_alloc(to, from->n) != 0)
        return -1;
    memcpy(to->t, from->t, from->n * sizeof(double));
    memcpy(to->x, from->x, from->n * sizeof(double));
    return 0;
}

/* Python's str.strip() white space, ASCII part */
static int is_space(char c)
{
    return c == ' ' || (c >= '\t' && c <= '\r') || (c >= '\x1c' && c <= '\x1f');
}

static int json_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* One JSON number (RFC 8259 grammar, what json.loads accepts besides NaN/Infinity,
 * which the scenario refuses anyway as non-finite). */
static int json_number(const char **p, double *value)
{
    const char *s = *p, *q = s;
    if (*q == '-')
        q++;
    if (*q == '0')
        q++;
    else if (*q >= '1' && *q <= '9')
        while (*q >= '0' && *q <= '9')
            q++;
    else
        return -1;
    if (*q == '.') {
        q++;
        if (!(*q >= '0' && *q <= '9'))
            return -1;
        while (*q >= '0' && *q <= '9')
            q++;
    }
    if (*q == 'e' || *q == 'E') {
        q++;
        if (*q == '+' || *q == '-')
            q++;
        if (!(*q >= '0' && *q <= '9'))
            return -1;
        while (*q >= '0' && *q <= '9')
            q++;
    }
    char buf[512];
    size_t n = (size_t)(q - s);
    if (n >= sizeof buf)
        return -1;
    memcpy(buf, s, n);
    buf[n] = '\0';
    *value = strtod(buf, NULL); /* correctly rounded, as Python's float() and int->float */
    *p = q;
    return 0;
}

static void skip(const char **p)
{
    while (json_space(**p))
        (*p)++;
}

/* _parse_waypoints + Scenario.from_dict's duration check (when check_duration: the
 * default duration, the last waypoint's time), on JSON waypoints; ``where`` names the
 * scenario in messages as scenario.py does */
static int parse_waypoints(const char *text, const char *where, int check_duration,
                           phri_scenario *out, char *err, size_t err_size)
{
    const char *p = text;
    size_t cap = 16, n = 0;
    double *t = malloc(cap * sizeof(double)), *x = malloc(cap * sizeof(double));
    if (!t || !x)
        goto oom;
    skip(&p);
    if (*p != '[')
        goto syntax;
    p++;
    skip(&p);
    if (*p == ']') {
        snprintf(err, err_size, "scenario %s: 'waypoints' must be a non-empty list of [t, x] "
                 "pairs, got []", where);
        goto fail;
    }
    for (;;) {
        double pair[2];
        skip(&p);
        if (*p != '[') {
            snprintf(err, err_size, "scenario %s: waypoint %zu must be a pair [t, x] of numbers",
                     where, n);
            goto fail;
        }
        p++;
        for (int k = 0; k < 2; k++) {
            skip(&p);
            if (json_number(&p, &pair[k]) != 0) {
                snprintf(err, err_size, "scenario %s: waypoint %zu must be a pair [t, x] of "
                         "numbers (the native plant reads plain JSON numbers)", where, n);
                goto fail;
            }
            skip(&p);
            if (k == 0 && *p++ != ',') {
                snprintf(err, err_size, "scenario %s: waypoint %zu must be a pair [t, x]",
                         where, n);
                goto fail;
            }
        }
        if (*p++ != ']') {
            snprintf(err, err_size, "scenario %s: waypoint %zu must be a pair [t, x]", where, n);
            goto fail;
        }
        if (n == (size_t)PHRI_MAX_WAYPOINTS) {
            snprintf(err, err_size, "scenario %s: more than %d waypoints", where,
                     PHRI_MAX_WAYPOINTS);
            goto fail;
        }
        char r1[40], r2[40];
        if (!isfinite(pair[0]) || !isfinite(pair[1])) {
            int k = isfinite(pair[0]) ? 1 : 0;
            snprintf(err, err_size, "scenario %s: waypoint %zu %s must be finite, got %s", where,
                     n, k ? "position" : "time", py_repr(pair[k], r1, sizeof r1));
            goto fail;
        }
        if (fabs(pair[1]) > PHRI_MAX_ABS_POSITION) {
            snprintf(err, err_size, "scenario %s: waypoint %zu position %s m is beyond +-%g m",
                     where, n, py_repr(pair[1], r1, sizeof r1), PHRI_MAX_ABS_POSITION);
            goto fail;
        }
        if (n == 0 && pair[0] < 0.0) {
            snprintf(err, err_size, "scenario %s: waypoint 0 time must be >= 0, got %s", where,
                     py_repr(pair[0], r1, sizeof r1));
            goto fail;
        }
        if (n > 0 && !(pair[0] - t[n - 1] >= PHRI_MIN_SEGMENT)) {
            snprintf(err, err_size, "scenario %s: waypoint times must increase strictly, by at "
                     "least %g s; waypoint %zu has t = %s after t = %s; sort the waypoints or "
                     "fix the times", where, PHRI_MIN_SEGMENT, n, py_repr(pair[0], r1, sizeof r1),
                     py_repr(t[n - 1], r2, sizeof r2));
            goto fail;
        }
        if (n == cap) {
            cap *= 2;
            double *t2 = realloc(t, cap * sizeof(double));
            if (!t2)
                goto oom;
            t = t2;
            double *x2 = realloc(x, cap * sizeof(double));
            if (!x2)
                goto oom;
            x = x2;
        }
        t[n] = pair[0];
        x[n] = pair[1];
        n++;
        skip(&p);
        if (*p == ',') {
            p++;
            continue;
        }
        if (*p == ']') {
            p++;
            break;
        }
        goto syntax;
    }
    skip(&p);
    if (*p != '\0')
        goto syntax;
    if (check_duration && !(0.0 < t[n - 1] && t[n - 1] <= PHRI_MAX_DURATION)) {
        char r1[40];
        snprintf(err, err_size, "scenario <inline>: duration must be in (0, %g] s, got %s; "
                 "set 'duration' or give a last waypoint at a later time", PHRI_MAX_DURATION,
                 py_repr(t[n - 1], r1, sizeof r1));
        goto fail;
    }
    out->t = t;
    out->x = x;
    out->n = n;
    return 0;
syntax:
    snprintf(err, err_size, "inline scenario waypoints are not valid JSON (a list of [t, x] "
             "pairs), at offset %ld", (long)(p - text));
    goto fail;
oom:
    snprintf(err, err_size, "out of memory reading the scenario");
fail:
    free(t);
    free(x);
    return -1;
}

/* -- a scenario file's TOML text (load_scenario's _from_toml_text) ----------------------
 * The subset a scenario file is written in: comment and blank lines, and `key = value`
 * lines with a bare key and a value that is a basic or literal one-line string, a
 * number, or an array (over several lines, comments and a trailing comma allowed) of
 * [t, x] number pairs. The numbers are read as tomllib reads them: underscores between
 * digits dropped, then the correctly rounded double of the decimal text (an integer's
 * too, as Python's float(int)). Anything else is refused by name. */

static const char *toml_ws(const char *p)
{
    while (*p == ' ' || *p == '\t')
        p++;
    return p;
}

/* the end of a line: white space, an optional comment, then a newline or the end */
static const char *toml_eol(const char *p)
{
    p = toml_ws(p);
    if (*p == '#')
        while (*p && *p != '\n')
            p++;
    if (*p == '\r' && p[1] == '\n')
        p++;
    if (*p == '\n')
        return p + 1;
    return *p == '\0' ? p : NULL;
}

/* One TOML number token at *p, copied without its underscores and leading '+' into buf
 * (JSON's number grammar then reads it); "inf" and "nan" as 1e999 and "nan". 0 or -1. */
static int toml_number_text(const char **p, char *buf, size_t size)
{
    const char *q = *p;
    size_t n = 0;
    if (*q == '+' || *q == '-') {
        if (*q == '-')
            buf[n++] = '-';
        q++;
    }
    if (strncmp(q, "inf", 3) == 0 || strncmp(q, "nan", 3) == 0) {
        const char *word = q[0] == 'i' ? "1e999" : "nan";
        if (n + strlen(word) + 1 > size)
            return -1;
        strcpy(buf + n, word);
        *p = q + 3;
        return 0;
    }
    int digits = 0;
    for (; (*q >= '0' && *q <= '9') || *q == '_' || *q == '.' || *q == 'e' || *q == 'E'
           || ((*q == '+' || *q == '-') && (q[-1] == 'e' || q[-1] == 'E')); q++) {
        if (*q == '_') {  /* only between two digits */
            if (!(q[-1] >= '0' && q[-1] <= '9') || !(q[1] >= '0' && q[1] <= '9'))
                return -1;
            continue;
        }
        if (*q >= '0' && *q <= '9')
            digits++;
        if (n + 2 > size)
            return -1;
        buf[n++] = *q;
    }
    if (!digits)
        return -1;
    buf[n] = '\0';
    *p = q;
    return 0;
}

/* A TOML array of number pairs at *p (past its '['), as JSON text in a new buffer. */
static char *toml_array_as_json(const char **p, char *err, size_t err_size)
{
    size_t cap = 256, n = 0;
    char *out = malloc(cap);
    if (!out)
        return NULL;
    int depth = 1;
    const char *q = *p;
    out[n++] = '[';
    while (depth > 0) {
        char num[512];
        const char *piece = NULL;
        char c = *q;
        if (c == '\0') {
            snprintf(err, err_size, "scenario <inline TOML> is not valid TOML: the waypoints "
                     "array is not closed");
            free(out);
            return NULL;
        }
        if (c == '#') {
            while (*q && *q != '\n')
                q++;
            continue;
        }
        if (c == ' ' || c == '\t' || c == '\n' || c == '\r') {
            q++;
            continue;
        }
        if (c == '[' || c == ',') {
            depth += c == '[';
            num[0] = c, num[1] = '\0';
            piece = num;
            q++;
        } else if (c == ']') {
            depth--;
            if (n > 0 && out[n - 1] == ',')  /* TOML allows a trailing comma */
                n--;
            num[0] = c, num[1] = '\0';
            piece = num;
            q++;
        } else if (toml_number_text(&q, num, sizeof num) == 0) {
            if (strcmp(num, "nan") == 0 || strcmp(num, "-nan") == 0) {
                snprintf(err, err_size, "scenario <inline TOML>: the waypoints must be finite "
                         "numbers, got nan");
                free(out);
                return NULL;
            }
            piece = num;
        } else {
            snprintf(err, err_size, "scenario <inline TOML>: the waypoints must be [t, x] pairs "
                     "of numbers (the native plant reads numbers, brackets and commas there), "
                     "at '%.20s'", q);
            free(out);
            return NULL;
        }
        size_t len = strlen(piece);
        if (n + len + 1 >= cap) {
            cap = 2 * (n + len + 1);
            char *bigger = realloc(out, cap);
            if (!bigger) {
                free(out);
                return NULL;
            }
            out = bigger;
        }
        memcpy(out + n, piece, len);
        n += len;
    }
    out[n] = '\0';
    *p = q;
    return out;
}

/* One one-line string at *p (at its quote): its text between the quotes (escapes kept as
 * written) in buf; 0, or -1 if it is not one. */
static int toml_string(const char **p, char *buf, size_t size)
{
    const char *q = *p;
    char quote = *q++;
    if (q[0] == quote && q[1] == quote)
        return -1;  /* a multi-line string: outside the subset */
    size_t n = 0;
    while (*q && *q != quote && *q != '\n') {
        if (quote == '"' && *q == '\\' && q[1])
            buf[n < size - 1 ? n++ : n] = *q++;
        buf[n < size - 1 ? n++ : n] = *q++;
    }
    if (*q != quote)
        return -1;
    buf[n] = '\0';
    *p = q + 1;
    return 0;
}

static int toml_blank(const char *s)
{
    for (; *s; s++)
        if (!is_space(*s))
            return 0;
    return 1;
}

/* Scenario.from_dict on the TOML text: the keys, the name, the description, the
 * waypoints, then the duration, checked in that order with scenario.py's messages. */
static int parse_toml(const char *text, phri_scenario *out, char *err, size_t err_size)
{
    const char *where = "<inline TOML>";
    char name[256] = "", unknown[256] = "", key[64];
    int has_name = 0, name_is_string = 0, has_desc = 0, desc_is_string = 0, has_duration = 0;
    int duration_is_number = 0;
    double duration = 0.0;
    char *waypoints = NULL;
    const char *p = text;
    int line = 1;
    while (*p) {
        const char *next = toml_eol(p);
        if (next) {  /* a blank or comment line */
            line += next > p && next[-1] == '\n';
            p = next;
            continue;
        }
        p = toml_ws(p);
        size_t k = 0;
        while ((isalnum((unsigned char)*p) || *p == '_' || *p == '-') && k < sizeof key - 1)
            key[k++] = *p++;
        key[k] = '\0';
        p = toml_ws(p);
        if (k == 0 || *p != '=') {
            snprintf(err, err_size, "scenario %s: line %d is not a `key = value` line of the "
                     "TOML subset the native plant reads (bare keys; strings, numbers and "
                     "arrays of [t, x] pairs)", where, line);
            goto fail;
        }
        p = toml_ws(p + 1);
        int seen = (strcmp(key, "name") == 0 && has_name)
                   || (strcmp(key, "description") == 0 && has_desc)
                   || (strcmp(key, "duration") == 0 && has_duration)
                   || (strcmp(key, "waypoints") == 0 && waypoints);
        if (seen) {
            snprintf(err, err_size, "scenario %s is not valid TOML: key '%s' is defined twice "
                     "(line %d)", where, key, line);
            goto fail;
        }
        char sval[256];
        double nval = 0.0;
        int kind;  /* 1 string, 2 number, 3 array */
        if (*p == '"' || *p == '\'') {
            if (toml_string(&p, sval, sizeof sval) != 0) {
                snprintf(err, err_size, "scenario %s: line %d: a one-line string of the TOML "
                         "subset the native plant reads", where, line);
                goto fail;
            }
            kind = 1;
        } else if (*p == '[') {
            p++;
            if (strcmp(key, "waypoints") != 0) {
                while (*p && *p != ']')  /* an unknown key's array: skip it */
                    p++;
                p += *p == ']';
            } else if (!(waypoints = toml_array_as_json(&p, err, err_size))) {
                if (!*err)
                    snprintf(err, err_size, "out of memory reading the scenario");
                goto fail;
            }
            kind = 3;
        } else {
            char num[512];
            if (toml_number_text(&p, num, sizeof num) != 0) {
                snprintf(err, err_size, "scenario %s: line %d: the value of '%s' is not a "
                         "string, number or array of the TOML subset the native plant reads",
                         where, line, key);
                goto fail;
            }
            const char *q = num;
            if (strcmp(num, "nan") == 0 || strcmp(num, "-nan") == 0)
                nval = NAN;
            else if (json_number(&q, &nval) != 0 || *q != '\0') {
                snprintf(err, err_size, "scenario %s is not valid TOML: line %d: '%s' is not a "
                         "number", where, line, num);
                goto fail;
            }
            kind = 2;
        }
        const char *end = toml_eol(p);
        if (!end) {
            snprintf(err, err_size, "scenario %s is not valid TOML: line %d: text after the "
                     "value of '%s'", where, line, key);
            goto fail;
        }
        for (const char *c = p; c < end; c++)
            line += *c == '\n';
        p = end;
        if (strcmp(key, "name") == 0) {
            has_name = 1, name_is_string = kind == 1;
            snprintf(name, sizeof name, "%s", kind == 1 ? sval : "");
        } else if (strcmp(key, "description") == 0) {
            has_desc = 1, desc_is_string = kind == 1;
        } else if (strcmp(key, "duration") == 0) {
            has_duration = 1, duration_is_number = kind == 2, duration = nval;
        } else if (strcmp(key, "waypoints") == 0) {
            if (kind != 3) {
                snprintf(err, err_size, "scenario %s (%s): 'waypoints' must be a non-empty list "
                         "of [t, x] pairs", where, name);
                goto fail;
            }
        } else {
            size_t u = strlen(unknown);
            snprintf(unknown + u, sizeof unknown - u, "%s'%s'", u ? ", " : "", key);
        }
    }
    if (*unknown) {
        snprintf(err, err_size, "scenario %s: unknown key(s) %s; allowed: description, "
                 "duration, name, waypoints", where, unknown);
        goto fail;
    }
    if (!has_name || !name_is_string || toml_blank(name)) {
        snprintf(err, err_size, "scenario %s: 'name' must be a non-empty string", where);
        goto fail;
    }
    if (has_desc && !desc_is_string) {
        snprintf(err, err_size, "scenario %s: 'description' must be a string", where);
        goto fail;
    }
    char wp_where[300];
    snprintf(wp_where, sizeof wp_where, "%s (%s)", where, name);
    if (!waypoints) {
        snprintf(err, err_size, "scenario %s: 'waypoints' must be a non-empty list of [t, x] "
                 "pairs, got None", wp_where);
        goto fail;
    }
    if (parse_waypoints(waypoints, wp_where, 0, out, err, err_size) != 0)
        goto fail;
    free(waypoints);
    waypoints = NULL;
    char r1[40];
    if (has_duration && !duration_is_number) {
        snprintf(err, err_size, "scenario %s: 'duration' must be a number", where);
        goto fail_scenario;
    }
    if (has_duration && !isfinite(duration)) {
        snprintf(err, err_size, "scenario %s: 'duration' must be finite, got %s", where,
                 py_repr(duration, r1, sizeof r1));
        goto fail_scenario;
    }
    double last = out->t[out->n - 1];
    if (!has_duration)
        duration = last;
    if (!(0.0 < duration && duration <= PHRI_MAX_DURATION)) {
        snprintf(err, err_size, "scenario %s: duration must be in (0, %g] s, got %s; set "
                 "'duration' or give a last waypoint at a later time", where, PHRI_MAX_DURATION,
                 py_repr(duration, r1, sizeof r1));
        goto fail_scenario;
    }
    if (duration < last) {
        snprintf(err, err_size, "scenario %s: duration %g s ends before the last waypoint at "
                 "t = %g s, which the task would never reach; set duration >= %g or drop the "
                 "waypoints after it", where, duration, last, last);
        goto fail_scenario;
    }
    return 0;
fail_scenario:
    phri_scenario_free(out);
fail:
    free(waypoints);
    return -1;
}

int phri_scenario_load(const char *spec, phri_scenario *out, char *err, size_t err_size)
{
    out->t = out->x = NULL;
    out->n = 0;
    if (spec == NULL) {
        snprintf(err, err_size, "scenario must be a name, a path or inline waypoints, got None");
        return -1;
    }
    /* strip() */
    const char *a = spec, *b = spec + strlen(spec);
    while (a < b && is_space(*a))
        a++;
    while (b > a && is_space(b[-1]))
        b--;
    size_t len = (size_t)(b - a);
    if (len == 0) {
        snprintf(err, err_size, "scenario must be a name, a path or inline waypoints, got '%s'",
                 spec);
        return -1;
    }
    char *text = malloc(len + 1);
    if (!text) {
        snprintf(err, err_size, "out of memory reading the scenario");
        return -1;
    }
    memcpy(text, a, len);
    text[len] = '\0';
    int rc = -1;
    if (text[0] == '[') {
        rc = parse_waypoints(text, "<inline> (inline)", 1, out, err, err_size);
    } else {
        int found = 0;
        for (size_t i = 0; i < PHRI_N_SHIPPED && !found; i++)
            if (strcmp(text, PHRI_SHIPPED[i].name) == 0) {
                const phri_scenario shipped = {(double *)PHRI_SHIPPED[i].t,
                                               (double *)PHRI_SHIPPED[i].x, PHRI_SHIPPED[i].n};
                found = 1;
                rc = phri_scenario_copy(&shipped, out);
                if (rc != 0)
                    snprintf(err, err_size, "out of memory reading the scenario");
            }
        /* TOML text always has a key = value (load_scenario's test, without the file) */
        if (!found && strchr(text, '=') && (strchr(text, '\n') || strncmp(text, "name", 4) == 0))
            rc = parse_toml(text, out, err, err_size);
        else if (!found)
            snprintf(err, err_size, "unknown scenario '%.200s': the native plant takes a shipped "
                     "scenario (%s), a scenario file's TOML text or inline JSON waypoints "
                     "[[t, x], ...]; it reads no file paths (phri-cosim and orchestrator.run "
                     "pass a file's text)", text, PHRI_SHIPPED_NAMES);
    }
    free(text);
    return rc;
}

void phri_scenario_reference(const phri_scenario *s, double t, double *x, double *v, double *a)
{
    /* i = bisect.bisect_right(times, t): the number of waypoint times <= t */
    size_t lo = 0, hi = s->n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (t < s->t[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    size_t i = lo;
    if (i == 0) {
        *x = s->x[0];
        *v = 0.0;
        *a = 0.0;
        return;
    }
    if (i == s->n) {
        *x = s->x[s->n - 1];
        *v = 0.0;
        *a = 0.0;
        return;
    }
    double t0 = s->t[i - 1], x0 = s->x[i - 1];
    double t1 = s->t[i], x1 = s->x[i];
    double T = t1 - t0;
    double sv = (t - t0) / T;
    double d = x1 - x0;
    double s2 = sv * sv;
    double s3 = s2 * sv;
    *x = x0 + d * (10.0 * s3 - 15.0 * s3 * sv + 6.0 * s3 * s2);
    *v = d / T * (30.0 * s2 - 60.0 * s3 + 30.0 * s3 * sv);
    *a = d / (T * T) * (60.0 * sv - 180.0 * s2 + 120.0 * s3);
}

/* -- deque ------------------------------------------------------------------ */

int phri_ring_init(phri_ring *r, size_t width)
{
    r->width = width;
    r->cap = 64;
    r->head = r->len = 0;
    r->data = malloc(r->cap * width * sizeof(double));
    return r->data ? 0 : -1;
}

void phri_ring_free(phri_ring *r)
{
    free(r->data);
    r->data = NULL;
    r->cap = r->len = r->head = 0;
}

void phri_ring_clear(phri_ring *r) { r->head = r->len = 0; }

double *phri_ring_at(const phri_ring *r, size_t i)
{
    return r->data + ((r->head + i) % r->cap) * r->width;
}

int phri_ring_push(phri_ring *r, const double *record)
{
    if (r->len == r->cap) {
        size_t cap = 2 * r->cap;
        double *data = malloc(cap * r->width * sizeof(double));
        if (!data)
            return -1;
        for (size_t i = 0; i < r->len; i++)
            memcpy(data + i * r->width, phri_ring_at(r, i), r->width * sizeof(double));
        free(r->data);
        r->data = data;
        r->cap = cap;
        r->head = 0;
    }
    memcpy(r->data + ((r->head + r->len) % r->cap) * r->width, record,
           r->width * sizeof(double));
    r->len++;
    return 0;
}

void phri_ring_pop_front(phri_ring *r)
{
    if (r->len) {
        r->head = (r->head + 1) % r->cap;
        r->len--;
    }
}

/* -- plant.py ------------------------------------------------------------------ */

/* _delayed(history, t, default): the latest record with time <= t, else NULL */
static const double *delayed(const phri_ring *r, double t)
{
    for (size_t i = r->len; i-- > 0;) {
        const double *e = phri_ring_at(r, i);
        if (e[0] <= t)
            return e;
    }
    return NULL;
}

/* _held_mean(commands, a, b, default): the mean over [a, b] of the held signal */
static double held_mean(const phri_ring *r, double a, double b, double fallback)
{
    size_t n = r->len; /* n = i + 1, i the latest record with time <= a + EPS */
    while (n > 0 && phri_ring_at(r, n - 1)[0] > a + PHRI_EPS)
        n--;
    double value = n > 0 ? phri_ring_at(r, n - 1)[1] : fallback;
    if (n == r->len || phri_ring_at(r, n)[0] >= b - PHRI_EPS)
        return value;
    double total = 0.0;
    double start = a;
    while (n < r->len && phri_ring_at(r, n)[0] < b - PHRI_EPS) {
        double end = phri_ring_at(r, n)[0];
        total += value * (end - start);
        start = end;
        value = phri_ring_at(r, n)[1];
        n++;
    }
    total += value * (b - start);
    return total / (b - a);
}

int phri_plant_init(phri_plant *plant, const phri_plant_params *p, phri_scenario *scenario)
{
    memset(plant, 0, sizeof *plant);
    plant->p = *p;
    plant->scenario = *scenario;
    scenario->t = scenario->x = NULL;
    scenario->n = 0;
    if (phri_ring_init(&plant->history, 3) != 0 || phri_ring_init(&plant->commands, 2) != 0) {
        phri_plant_free(plant);
        return -1;
    }
    phri_plant_reset(plant, 0.0);
    return 0;
}

void phri_plant_free(phri_plant *plant)
{
    phri_scenario_free(&plant->scenario);
    phri_ring_free(&plant->history);
    phri_ring_free(&plant->commands);
}

/* _outputs(F_h, F_r) */
static void outputs(phri_plant *plant, double F_h, double F_r)
{
    const phri_plant_params *p = &plant->p;
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, plant->t, &x_des, &v_des, &a_des);
    plant->v_noise_term = p->v_noise * phri_rng_normal(&plant->rng);
    double v_meas = plant->v + plant->v_noise_term;
    double F_r_meas = F_r + p->F_noise * phri_rng_normal(&plant->rng);
    double *o = plant->out;
    o[PHRI_OUT_X] = plant->x;
    o[PHRI_OUT_V] = plant->v;
    o[PHRI_OUT_V_MEAS] = v_meas;
    o[PHRI_OUT_F_H] = F_h;
    o[PHRI_OUT_F_R_MEAS] = F_r_meas;
    o[PHRI_OUT_F_R_ACT] = F_r;
    o[PHRI_OUT_X_DES] = x_des;
    o[PHRI_OUT_V_DES] = v_des;
}

void phri_plant_reset(phri_plant *plant, double t0)
{
    double v, a;
    phri_rng_seed(&plant->rng, plant->p.seed);
    plant->t = t0;
    phri_scenario_reference(&plant->scenario, plant->t, &plant->x, &v, &a);
    plant->v = 0.0;
    plant->F_act = 0.0;
    plant->F_h = plant->F_act_before = 0.0;
    plant->t_sample = t0;
    plant->n_samples = 0;
    phri_ring_clear(&plant->history);
    phri_ring_clear(&plant->commands);
    const double first[3] = {plant->t, plant->x, plant->v};
    phri_ring_push(&plant->history, first); /* capacity >= 1 after init: cannot fail */
    outputs(plant, 0.0, 0.0);
}

/* human_force(): the virtual human's PD on its delayed view, saturated */
static double human_force(const phri_plant *plant)
{
    const phri_plant_params *p = &plant->p;
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, plant->t, &x_des, &v_des, &a_des);
    const double *seen = delayed(&plant->history, plant->t - p->human_delay + PHRI_EPS);
    if (seen == NULL)
        seen = phri_ring_at(&plant->history, 0);
    double F = p->Kp_h * (x_des - seen[1]) + p->Kd_h * (v_des - seen[2]);
    /* min(max(F, -F_h_max), F_h_max) with Python's max/min choice on ties */
    double lo = -p->F_h_max;
    if (lo > F)
        F = lo;
    if (p->F_h_max < F)
        F = p->F_h_max;
    return F;
}

/* the actuator over [plant->t, plant->t + h]: delay, then first-order lag */
static void actuate(phri_plant *plant, double h)
{
    const phri_plant_params *p = &plant->p;
    double F_delayed = held_mean(&plant->commands, plant->t - p->act_delay,
                                 plant->t + h - p->act_delay, 0.0);
    double alpha = p->act_tau > 0.0 ? 1.0 - exp(-h / p->act_tau) : 1.0;
    plant->F_act += alpha * (F_delayed - plant->F_act);
}

/* drop what no delay can reach any more */
static void forget(phri_plant *plant)
{
    double horizon = plant->t - PHRI_MAX_HISTORY;
    while (plant->history.len > 1 && phri_ring_at(&plant->history, 1)[0] <= horizon)
        phri_ring_pop_front(&plant->history);
    while (plant->commands.len > 1 && phri_ring_at(&plant->commands, 1)[0] <= horizon)
        phri_ring_pop_front(&plant->commands);
}

int phri_plant_step(phri_plant *plant, double t, double h, double F_r)
{
    const phri_plant_params *p = &plant->p;
    plant->t = t;
    const double command[2] = {plant->t, F_r};
    if (phri_ring_push(&plant->commands, command) != 0)
        return -1;
    actuate(plant, h);
    double F_h = human_force(plant);
    /* table (2.5): exact zero-order-hold integration */
    double F = F_h + plant->F_act;
    plant->x += plant->v * h + F * h * h / (2.0 * p->M);
    plant->v += F * h / p->M;
    plant->t = t + h;
    const double seen[3] = {plant->t, plant->x, plant->v};
    if (phri_ring_push(&plant->history, seen) != 0)
        return -1;
    forget(plant);
    outputs(plant, F_h, plant->F_act);
    return 0;
}

int phri_plant_sample(phri_plant *plant, double t, double Ts, double F_r, int again)
{
    if (again) {
        plant->F_act = plant->F_act_before;
        phri_ring_at(&plant->commands, plant->commands.len - 1)[1] = F_r;
    } else {
        plant->t = t;
        if (plant->n_samples > 0) { /* the end of the step that ends at t (the reset did t0's) */
            const double seen[3] = {plant->t, plant->x, plant->v};
            if (phri_ring_push(&plant->history, seen) != 0)
                return -1;
            forget(plant);
            outputs(plant, plant->F_h, plant->F_act);
        }
        const double command[2] = {plant->t, F_r};
        if (phri_ring_push(&plant->commands, command) != 0)
            return -1;
        plant->F_act_before = plant->F_act;
        plant->t_sample = t;
        plant->n_samples++;
    }
    actuate(plant, Ts);
    plant->F_h = human_force(plant);
    return 0;
}

void phri_plant_derivatives(const phri_plant *plant, double *dx, double *dv)
{
    *dx = plant->v;
    *dv = (plant->F_h + plant->F_act) / plant->p.M;
}

void phri_plant_observe(phri_plant *plant, double t)
{
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, t, &x_des, &v_des, &a_des);
    double *o = plant->out;
    o[PHRI_OUT_X] = plant->x;
    o[PHRI_OUT_V] = plant->v;
    o[PHRI_OUT_V_MEAS] = plant->v + plant->v_noise_term;
    o[PHRI_OUT_X_DES] = x_des;
    o[PHRI_OUT_V_DES] = v_des;
}
