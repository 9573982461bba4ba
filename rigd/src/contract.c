/* The configure contract: a trial checked against the JSON Schema vsctl generates from its
 * configuration field table (trial_schema.h, docs/rig-trial.schema.json), the same document
 * the Python daemon enforces (vsctl/riglink/contract.py).  This evaluator knows exactly the
 * keywords that schema uses: type (a name or a list), properties, required,
 * additionalProperties (false), items, minItems, maxItems, enum, minimum, maximum,
 * exclusiveMinimum, exclusiveMaximum, maxLength; each applies only to values of its type.
 * It walks only as deep as the schema does, so a hostile value nested 400 deep under an
 * unknown key is refused at that key. */
#include <cjson/cJSON.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"
#include "trial_schema.h"

static cJSON *schema_root;
static pthread_once_t schema_once = PTHREAD_ONCE_INIT;

static void free_schema(void) { cJSON_Delete(schema_root); }

static void parse_schema(void) {
    schema_root = cJSON_Parse(VSRIG_TRIAL_SCHEMA);
    if (schema_root != NULL) atexit(free_schema);
}

static int is_type(const cJSON *v, const char *t) {
    if (strcmp(t, "object") == 0) return cJSON_IsObject(v);
    if (strcmp(t, "array") == 0) return cJSON_IsArray(v);
    if (strcmp(t, "string") == 0) return cJSON_IsString(v);
    if (strcmp(t, "boolean") == 0) return cJSON_IsBool(v);
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) return 0;
    if (strcmp(t, "number") == 0) return 1;
    return strcmp(t, "integer") == 0 && v->valuedouble == floor(v->valuedouble);
}

static int type_matches(const cJSON *v, const cJSON *type) {
    if (cJSON_IsString(type)) return is_type(v, type->valuestring);
    const cJSON *t;
    cJSON_ArrayForEach(t, type) if (cJSON_IsString(t) && is_type(v, t->valuestring)) return 1;
    return 0;
}

static void describe(const cJSON *v, char out[48]) {
    char *text = cJSON_PrintUnformatted(v);
    if (text == NULL) {
        snprintf(out, 48, "?");
        return;
    }
    if (strlen(text) > 40) snprintf(out, 48, "%.37s...", text);
    else snprintf(out, 48, "%s", text);
    cJSON_free(text);
}

static size_t utf8_chars(const char *s) {
    size_t n = 0;
    for (; *s; s++) n += ((unsigned char)*s & 0xC0) != 0x80;
    return n;
}

static double bound(const cJSON *schema, const char *key, int *present) {
    const cJSON *b = cJSON_GetObjectItemCaseSensitive(schema, key);
    *present = cJSON_IsNumber(b);
    return *present ? b->valuedouble : 0.0;
}

/* 0 if v satisfies schema; else -1 with "path: what" in err */
static int check(const cJSON *v, const cJSON *schema, const char *path, char *err,
                 size_t errlen) {
    char got[48];
    const cJSON *type = cJSON_GetObjectItemCaseSensitive(schema, "type");
    if (type != NULL && !type_matches(v, type)) {
        describe(v, got);
        char want[64] = "";
        const cJSON *t;
        if (cJSON_IsString(type)) {
            snprintf(want, sizeof want, "%s", type->valuestring);
        } else {
            cJSON_ArrayForEach(t, type) {
                if (want[0]) strncat(want, " or ", sizeof want - strlen(want) - 1);
                strncat(want, t->valuestring, sizeof want - strlen(want) - 1);
            }
        }
        snprintf(err, errlen, "%s: got %s, expected %s", path, got, want);
        return -1;
    }
    char sub[256];
    if (cJSON_IsObject(v)) {
        const cJSON *props = cJSON_GetObjectItemCaseSensitive(schema, "properties");
        const cJSON *req = cJSON_GetObjectItemCaseSensitive(schema, "required");
        const cJSON *r;
        cJSON_ArrayForEach(r, req) {
            if (cJSON_IsString(r) && cJSON_GetObjectItemCaseSensitive(v, r->valuestring) == NULL) {
                snprintf(err, errlen, "%s.%s: missing", path, r->valuestring);
                return -1;
            }
        }
        const cJSON *extra = cJSON_GetObjectItemCaseSensitive(schema, "additionalProperties");
        const cJSON *e;
        cJSON_ArrayForEach(e, v) {
            const cJSON *ps = cJSON_GetObjectItemCaseSensitive(props, e->string);
            if (ps == NULL) {
                if (cJSON_IsFalse(extra)) {
                    snprintf(err, errlen, "%s.%.60s: unknown key", path, e->string);
                    return -1;
                }
                continue;
            }
            snprintf(sub, sizeof sub, "%s.%s", path, e->string);
            if (check(e, ps, sub, err, errlen) != 0) return -1;
        }
    } else if (cJSON_IsArray(v)) {
        int n = cJSON_GetArraySize(v), has;
        double lo = bound(schema, "minItems", &has);
        if (!has) lo = 0;
        double hi = bound(schema, "maxItems", &has);
        if (!has) hi = n;
        if (n < lo || n > hi) {
            if (lo == hi) snprintf(err, errlen, "%s: got a list of %d, expected %g values",
                                   path, n, lo);
            else snprintf(err, errlen, "%s: got a list of %d, expected %g to %g values", path,
                          n, lo, hi);
            return -1;
        }
        const cJSON *items = cJSON_GetObjectItemCaseSensitive(schema, "items");
        int i = 0;
        const cJSON *e;
        cJSON_ArrayForEach(e, v) {
            snprintf(sub, sizeof sub, "%s[%d]", path, i++);
            if (items != NULL && check(e, items, sub, err, errlen) != 0) return -1;
        }
    } else if (cJSON_IsString(v)) {
        const cJSON *choices = cJSON_GetObjectItemCaseSensitive(schema, "enum");
        if (choices != NULL) {
            int found = 0;
            const cJSON *c;
            cJSON_ArrayForEach(c, choices) found |= cJSON_IsString(c) &&
                                                    strcmp(c->valuestring, v->valuestring) == 0;
            if (!found) {
                describe(v, got);
                snprintf(err, errlen, "%s: got %s, expected one of the schema's values", path,
                         got);
                return -1;
            }
        }
        int has;
        double most = bound(schema, "maxLength", &has);
        if (has && (double)utf8_chars(v->valuestring) > most) {
            snprintf(err, errlen, "%s: longer than %g characters", path, most);
            return -1;
        }
    } else if (cJSON_IsNumber(v)) {
        double d = v->valuedouble;
        static const char *const keys[] = {"minimum", "exclusiveMinimum", "maximum",
                                           "exclusiveMaximum"};
        static const char *const words[] = {">=", ">", "<=", "<"};
        for (int k = 0; k < 4; k++) {
            int has;
            double b = bound(schema, keys[k], &has);
            int ok = !has || (k == 0 ? d >= b : k == 1 ? d > b : k == 2 ? d <= b : d < b);
            if (!ok) {
                describe(v, got);
                snprintf(err, errlen, "%s: got %s, expected a number %s %g", path, got,
                         words[k], b);
                return -1;
            }
        }
    }
    return 0;
}

int vsrig_trial_check(const cJSON *trial, char *err, size_t errlen) {
    pthread_once(&schema_once, parse_schema);
    if (schema_root == NULL) {
        snprintf(err, errlen, "the daemon's trial schema does not parse (a build error)");
        return -1;
    }
    return check(trial, schema_root, "trial", err, errlen);
}
