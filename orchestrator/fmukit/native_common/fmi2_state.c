/* FMU states for both native FMUs (fmi2GetFMUstate ... fmi2DeSerializeFMUstate): one
 * serialised byte string, also in memory: the model's magic, then what its save hook
 * writes. See fmi2_instance.h. */
#include "fmi2_instance.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define M FI_MODEL

/* -- serialised states ----------------------------------------------------- */

void fi_put(FiWriter *w, const void *p, size_t n)
{
    if (w->failed)
        return;
    if (w->len + n > w->cap) {
        size_t cap = w->cap ? w->cap : 1024;
        while (cap < w->len + n)
            cap *= 2;
        unsigned char *d = realloc(w->data, cap);
        if (!d) {
            w->failed = 1;
            return;
        }
        w->data = d;
        w->cap = cap;
    }
    memcpy(w->data + w->len, p, n);
    w->len += n;
}

void fi_put_u64(FiWriter *w, uint64_t v) { fi_put(w, &v, sizeof v); }
void fi_put_f64(FiWriter *w, double v) { fi_put(w, &v, sizeof v); }

void fi_get(FiReader *r, void *out, size_t n)
{
    if (r->failed || r->left < n) {
        r->failed = 1;
        memset(out, 0, n);
        return;
    }
    memcpy(out, r->p, n);
    r->p += n;
    r->left -= n;
}

uint64_t fi_get_u64(FiReader *r)
{
    uint64_t v;
    fi_get(r, &v, sizeof v);
    return v;
}

double fi_get_f64(FiReader *r)
{
    double v;
    fi_get(r, &v, sizeof v);
    return v;
}

/* -- FMI: FMU states (one serialised byte string, also in memory) ------------ */

typedef struct {
    size_t size;
    unsigned char *bytes;
} Snapshot;

/* the magic, then the model's state, into s; 0, or -1 out of memory */
static int serialize(FiInstance *in, Snapshot *s)
{
    FiWriter w = {0};
    fi_put(&w, M.state_magic, 8);
    if (M.save(in, &w) != 0 || w.failed) {
        free(w.data);
        return -1;
    }
    free(s->bytes);
    s->bytes = w.data;
    s->size = w.len;
    return 0;
}

/* restore `bytes` into the instance; returns 0, or -1 with err (instance unchanged) */
static int deserialize(FiInstance *in, const unsigned char *bytes, size_t size, char *err,
                       size_t err_size)
{
    if (size < 8 || memcmp(bytes, M.state_magic, 8) != 0) {
        snprintf(err, err_size, "not an FMU state of %s (format %s)", M.model_identifier,
                 M.state_magic);
        return -1;
    }
    if (M.state_size && size != M.state_size) {
        snprintf(err, err_size, "truncated or corrupt FMU state (%zu bytes, expected %zu)", size,
                 M.state_size);
        return -1;
    }
    FiReader r = {bytes + 8, size - 8, 0};
    if (M.restore(in, &r, size, err, err_size) != 0)
        return -1;
    in->dirty = 0;
    fi_clear_errors(in);
    free(in->broken);
    in->broken = NULL;
    return 0;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    FiInstance *in = c;
    fi_ensure_core(in);
    if (!in->has_core) {
        fi_log(in, fmi2Error, "%s: fmi2GetFMUstate failed: %s", M.who, M.no_core_to_save);
        return fmi2Error;
    }
    Snapshot *s = *state;
    int fresh = s == NULL;
    if (fresh && !(s = calloc(1, sizeof *s)))
        return fmi2Error;
    if (serialize(in, s) != 0) {
        if (fresh)
            free(s);
        fi_log(in, fmi2Error, "%s: fmi2GetFMUstate failed: out of memory", M.who);
        return fmi2Error;
    }
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    FiInstance *in = c;
    Snapshot *s = state;
    char err[FI_MSG];
    if (!s || deserialize(in, s->bytes, s->size, err, sizeof err) != 0) {
        char text[FI_MSG + 64];
        snprintf(text, sizeof text, "fmi2SetFMUstate failed: %s", s ? err : "NULL state");
        free(in->broken);
        in->broken = fi_copy_string(text);
        fi_log(in, fmi2Error, "%s: %s; the instance must be reset", M.who, text);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        Snapshot *s = *state;
        free(s->bytes);
        free(s);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c;
    *size = ((Snapshot *)state)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    Snapshot *s = state;
    if (size < s->size) {
        fi_log(c, fmi2Error, "%s: fmi2SerializeFMUstate: buffer of %zu bytes, the state needs "
               "%zu", M.who, size, s->size);
        return fmi2Error;
    }
    memcpy(bytes, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    FiInstance *in = c;
    if (M.state_size ? size != M.state_size || memcmp(bytes, M.state_magic, 8) != 0
                     : size < 8 || memcmp(bytes, M.state_magic, 8) != 0) {
        if (M.state_size)
            fi_log(in, fmi2Error, "%s: fmi2DeSerializeFMUstate: not a serialised state of %s "
                   "(format %s, %zu bytes), got %zu bytes", M.who, M.model_identifier,
                   M.state_magic, M.state_size, size);
        else
            fi_log(in, fmi2Error, "%s: fmi2DeSerializeFMUstate: not a serialised state of %s "
                   "(format %s)", M.who, M.model_identifier, M.state_magic);
        return fmi2Error;
    }
    Snapshot *s = calloc(1, sizeof *s);
    unsigned char *copy = malloc(size);
    if (!s || !copy) {
        free(s);
        free(copy);
        return fmi2Error;
    }
    memcpy(copy, bytes, size);
    s->bytes = copy;
    s->size = size;
    if (state && *state)
        fmi2FreeFMUstate(c, state);
    *state = s;
    return fmi2OK;
}
