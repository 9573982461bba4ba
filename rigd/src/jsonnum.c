/* Numbers in the JSON the daemon writes, exactly: cJSON prints a double with 15 significant
 * digits whenever they read back within DBL_EPSILON of it, which can lose the last bit (a
 * configuration echoed as the rig will run it must be the one it runs, bit for bit).  Here a
 * number is printed with 15 significant digits when strtod reads them back as the same double,
 * else with 17 (always exact); NaN and infinities as null, as orjson writes them.  It goes into
 * the tree as a raw item; cJSON still does all parsing and the rest of the printing. */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "internal.h"

static void format_exact(double d, char out[32]) {
    if (!isfinite(d)) {
        snprintf(out, 32, "null");
        return;
    }
    snprintf(out, 32, "%.15g", d);
    if (strtod(out, NULL) != d) snprintf(out, 32, "%.17g", d);  /* 17 digits: always exact */
}

cJSON *vsrig_json_number(double d) {
    char buf[32];
    format_exact(d, buf);
    return cJSON_CreateRaw(buf);
}

cJSON *vsrig_json_pair(const double v[2]) {
    cJSON *a = cJSON_CreateArray();
    cJSON_AddItemToArray(a, vsrig_json_number(v[0]));
    cJSON_AddItemToArray(a, vsrig_json_number(v[1]));
    return a;
}

void vsrig_json_exact(cJSON *item) {
    for (cJSON *c = item ? item->child : NULL; c != NULL;) {
        cJSON *next = c->next;
        if (cJSON_IsNumber(c)) {
            cJSON *raw = vsrig_json_number(c->valuedouble);
            if (raw != NULL) {  /* the raw item takes the old one's key over */
                raw->string = c->string;
                raw->type |= c->type & cJSON_StringIsConst;
                c->string = NULL;
                cJSON_ReplaceItemViaPointer(item, c, raw);
            }
        } else {
            vsrig_json_exact(c);
        }
        c = next;
    }
}
