/* The scenario of a table carried by a virtual human: the twin of
 * plant_fmu/core/scenario.py (waypoints as JSON or a scenario file's TOML text, and the
 * minimum-jerk reference). See table_plant.h. Every expression below is written in the
 * operation order of its Python original (cited), because the two implementations must
 * agree to the last bit. */
#include "table_plant.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "phri_plant_generated.h"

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

