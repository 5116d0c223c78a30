/* vectors: reader of firmware/test/vectors.txt (format in firmware/PROTOCOL.md). */
#ifndef BETTY_VECTORS_H
#define BETTY_VECTORS_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VEC_MAX_BYTES 256
#define VEC_MAX_KEYS 12
#define VEC_MAX_LIST 10

typedef struct {
    char kind[16];
    char name[64];
    uint8_t bytes[VEC_MAX_BYTES];
    int nbytes;
    int nkeys;
    char key[VEC_MAX_KEYS][16];
    long values[VEC_MAX_KEYS][VEC_MAX_LIST];
    int nvalues[VEC_MAX_KEYS];
    char text[VEC_MAX_KEYS][16];   /* a non-numeric value, as written */
} vec_t;

/* Value i of key k of v; exits with a message naming the vector if missing. */
static long vec_get(const vec_t *v, const char *k, int i)
{
    for (int j = 0; j < v->nkeys; j++) {
        if (strcmp(v->key[j], k) == 0) {
            if (i >= v->nvalues[j]) {
                fprintf(stderr, "vector %s: key %s has %d values, need index %d\n", v->name,
                        k, v->nvalues[j], i);
                exit(2);
            }
            return v->values[j][i];
        }
    }
    fprintf(stderr, "vector %s %s: missing key %s\n", v->kind, v->name, k);
    exit(2);
}

/* Text value of key k (for dir=), or NULL. */
static inline const char *vec_text(const vec_t *v, const char *k)
{
    for (int j = 0; j < v->nkeys; j++) {
        if (strcmp(v->key[j], k) == 0) {
            return v->text[j];
        }
    }
    return NULL;
}

/* Parse one line into v; 0 for a comment or blank line, 1 for a vector, exits on bad form. */
static int vec_parse_line(char *line, vec_t *v, int lineno)
{
    char *save = NULL, *tok, *hash = strchr(line, '#');

    if (hash) {
        *hash = '\0';
    }
    memset(v, 0, sizeof *v);
    tok = strtok_r(line, " \t\r\n", &save);
    if (tok == NULL) {
        return 0;
    }
    snprintf(v->kind, sizeof v->kind, "%s", tok);
    tok = strtok_r(NULL, " \t\r\n", &save);
    char *hex = strtok_r(NULL, " \t\r\n", &save);
    if (tok == NULL || hex == NULL || strlen(hex) % 2 || strlen(hex) / 2 > VEC_MAX_BYTES) {
        fprintf(stderr, "vectors.txt:%d: expected <kind> <name> <hex>\n", lineno);
        exit(2);
    }
    snprintf(v->name, sizeof v->name, "%s", tok);
    v->nbytes = (int)strlen(hex) / 2;
    for (int i = 0; i < v->nbytes; i++) {
        char two[3] = {hex[2 * i], hex[2 * i + 1], 0};
        char *end;
        v->bytes[i] = (uint8_t)strtoul(two, &end, 16);
        if (*end) {
            fprintf(stderr, "vectors.txt:%d: bad hex %s\n", lineno, two);
            exit(2);
        }
    }
    while ((tok = strtok_r(NULL, " \t\r\n", &save)) != NULL) {
        char *eq = strchr(tok, '=');
        if (eq == NULL || v->nkeys == VEC_MAX_KEYS) {
            fprintf(stderr, "vectors.txt:%d: bad key=value %s\n", lineno, tok);
            exit(2);
        }
        *eq = '\0';
        int k = v->nkeys++;
        snprintf(v->key[k], sizeof v->key[k], "%s", tok);
        snprintf(v->text[k], sizeof v->text[k], "%s", eq + 1);
        char *p = eq + 1;
        while (*p && v->nvalues[k] < VEC_MAX_LIST) {
            char *end;
            long val = strtol(p, &end, 10);
            if (end == p) {
                break;   /* a text value such as dir=fw */
            }
            v->values[k][v->nvalues[k]++] = val;
            p = (*end == ',') ? end + 1 : end;
        }
    }
    return 1;
}

/* Call fn on every vector of the file; returns how many there were. */
static int vec_for_each(const char *path, void (*fn)(const vec_t *v))
{
    FILE *f = fopen(path, "r");
    char line[2048];
    int lineno = 0, count = 0;
    static vec_t v;

    if (f == NULL) {
        fprintf(stderr, "cannot open test vectors %s\n", path);
        exit(2);
    }
    while (fgets(line, sizeof line, f)) {
        lineno++;
        if (vec_parse_line(line, &v, lineno)) {
            fn(&v);
            count++;
        }
    }
    fclose(f);
    return count;
}

#endif
