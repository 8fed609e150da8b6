/* testfs.h - scratch files for the unit tests: a private temporary folder,
 * files written into it, and their removal. Shared by the parser tests. */
#ifndef SFM_TESTFS_H
#define SFM_TESTFS_H
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define TESTFS_MAX_FILES 96
static char g_dir[96];
static char g_files[TESTFS_MAX_FILES][192];
static int g_nfiles;

/* mkdtemp under /tmp with the given prefix; exits on failure. The template's
 * six trailing characters are written here rather than spelled out. */
static inline void testfs_open(const char *prefix)
{
    size_t n = (size_t)snprintf(g_dir, sizeof g_dir, "/tmp/%s.", prefix);
    for (int i = 0; i < 6 && n + 1 < sizeof g_dir; i++) g_dir[n++] = 'X';
    g_dir[n] = 0;
    if (mkdtemp(g_dir) == NULL) { perror("mkdtemp"); exit(2); }
}

/* Write len bytes to <dir>/name; returns the full path (static storage). */
static inline const char *write_file_n(const char *name, const char *data, size_t len)
{
    if (g_nfiles >= TESTFS_MAX_FILES) { fprintf(stderr, "too many files\n"); exit(2); }
    char *p = g_files[g_nfiles++];
    snprintf(p, sizeof g_files[0], "%s/%s", g_dir, name);
    FILE *f = fopen(p, "wb");
    if (f == NULL || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
        fprintf(stderr, "cannot write %s\n", p);
        exit(2);
    }
    return p;
}

static inline const char *write_file(const char *name, const char *content)
{
    return write_file_n(name, content, strlen(content));
}

/* Remove the files and the folder; 0 on success. */
static inline int testfs_close(void)
{
    for (int i = 0; i < g_nfiles; ++i) (void)unlink(g_files[i]);
    if (rmdir(g_dir) != 0) { perror("rmdir"); return -1; }
    return 0;
}

/* The number after "key": in a flat JSON object; -1e300 when absent. */
static inline double test_json_num(const char *js, const char *key)
{
    char pat[128];
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    const char *p = strstr(js, pat);
    return p ? strtod(p + strlen(pat), NULL) : -1e300;
}

/* Strict JSON (RFC 8259) validation of a summary: one value, objects,
 * arrays, strings with their escapes, numbers in JSON's grammar (no nan,
 * inf, hex or leading +), true, false, null, and nothing after it but
 * whitespace. Returns 1 when js is valid, 0 when not. */
static inline int tj_ws(const char *s, int i) { while (s[i] == ' ' || s[i] == '\t' || s[i] == '\n' || s[i] == '\r') i++; return i; }
static inline int tj_value(const char *s, int i, int depth);
static inline int tj_string(const char *s, int i)
{
    if (s[i] != '"') return -1;
    for (i++; s[i] && s[i] != '"'; i++) {
        if ((unsigned char)s[i] < 0x20) return -1;
        if (s[i] == '\\') {
            i++;
            if (s[i] == 'u') {
                for (int k = 1; k <= 4; k++) if (!isxdigit((unsigned char)s[i + k])) return -1;
                i += 4;
            } else if (!s[i] || !strchr("\"\\/bfnrt", s[i])) return -1;
        }
    }
    return s[i] == '"' ? i + 1 : -1;
}
static inline int tj_number(const char *s, int i)
{
    int j = i;
    if (s[j] == '-') j++;
    if (s[j] == '0') j++;
    else if (s[j] >= '1' && s[j] <= '9') while (isdigit((unsigned char)s[j])) j++;
    else return -1;
    if (s[j] == '.') { j++; if (!isdigit((unsigned char)s[j])) return -1; while (isdigit((unsigned char)s[j])) j++; }
    if (s[j] == 'e' || s[j] == 'E') {
        j++;
        if (s[j] == '+' || s[j] == '-') j++;
        if (!isdigit((unsigned char)s[j])) return -1;
        while (isdigit((unsigned char)s[j])) j++;
    }
    return j;
}
static inline int tj_value(const char *s, int i, int depth)
{
    i = tj_ws(s, i);
    if (depth > 64) return -1;
    if (s[i] == '{' || s[i] == '[') {
        char close = s[i] == '{' ? '}' : ']';
        int obj = s[i] == '{';
        i = tj_ws(s, i + 1);
        if (s[i] == close) return i + 1;
        for (;;) {
            if (obj) {
                i = tj_string(s, tj_ws(s, i));
                if (i < 0) return -1;
                i = tj_ws(s, i);
                if (s[i] != ':') return -1;
                i++;
            }
            i = tj_value(s, i, depth + 1);
            if (i < 0) return -1;
            i = tj_ws(s, i);
            if (s[i] == ',') { i++; continue; }
            return s[i] == close ? i + 1 : -1;
        }
    }
    if (s[i] == '"') return tj_string(s, i);
    if (!strncmp(s + i, "true", 4)) return i + 4;
    if (!strncmp(s + i, "false", 5)) return i + 5;
    if (!strncmp(s + i, "null", 4)) return i + 4;
    return tj_number(s, i);
}
static inline int test_json_strict(const char *js)
{
    int i = tj_value(js, 0, 0);
    if (i < 0) return 0;
    return js[tj_ws(js, i)] == '\0';
}

/* Read up to max TUM rows (t tx ty tz qx qy qz qw); -1 if unreadable. */
static inline int test_load_tum(const char *path, double (*rows)[8], int max)
{
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    int n = 0;
    while (n < max && fscanf(f, "%lf %lf %lf %lf %lf %lf %lf %lf", &rows[n][0], &rows[n][1], &rows[n][2],
                             &rows[n][3], &rows[n][4], &rows[n][5], &rows[n][6], &rows[n][7]) == 8)
        n++;
    fclose(f);
    return n;
}

/* Run a shell command, capture stdout+stderr into out; the exit status, or
 * -1 when it did not exit normally. */
#include <sys/wait.h>
static inline int test_run_cmd(const char *cmd, char *out, size_t outlen)
{
    char full[4096];
    snprintf(full, sizeof full, "%s 2>&1", cmd);
    FILE *p = popen(full, "r");
    if (!p) return -1;
    size_t n = fread(out, 1, outlen - 1, p);
    out[n] = 0;
    int st = pclose(p);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}
#endif
