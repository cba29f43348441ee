/* newt_table.c - CSV tables read as Python's csv.DictReader (excel dialect) and float() read
 * them, with the Python twins' messages; linear interpolation as TorqueTable computes it. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif

#include "newt_table.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FIELD_LIMIT 131072 /* csv.field_size_limit() default */

/* ---- float() ------------------------------------------------------------------------------ */

static int digitpart(const char **p, char *out, size_t *o, size_t n)
{
    const char *s = *p;
    if (!(*s >= '0' && *s <= '9')) return 0;
    while (1) {
        if (*o + 1 >= n) return 0;
        out[(*o)++] = *s++;
        if (*s == '_' && s[1] >= '0' && s[1] <= '9') s++;
        else if (!(*s >= '0' && *s <= '9')) break;
    }
    *p = s;
    return 1;
}

static int ieq(const char *a, const char *b)
{
    for (; *a && *b; a++, b++)
        if ((*a | 0x20) != *b) return 0;
    return *a == *b;
}

int newt_parse_float(const char *text, double *out)
{
    char buf[512];
    size_t o = 0;
    const char *p = text;
    int neg = 0, had_int, had_frac = 0;
    char *end;

    if (*p == '+' || *p == '-') neg = *p++ == '-';
    if (ieq(p, "inf") || ieq(p, "infinity")) {
        *out = neg ? -HUGE_VAL : HUGE_VAL;
        return 0;
    }
    if (ieq(p, "nan")) {
        *out = neg ? -NAN : NAN;
        return 0;
    }
    if (neg) buf[o++] = '-';
    had_int = digitpart(&p, buf, &o, sizeof buf);
    if (*p == '.') {
        p++;
        buf[o++] = *localeconv()->decimal_point; /* strtod reads the C library's locale */
        had_frac = digitpart(&p, buf, &o, sizeof buf);
    }
    if (!had_int && !had_frac) return -1;
    if (*p == 'e' || *p == 'E') {
        p++;
        buf[o++] = 'e';
        if (*p == '+' || *p == '-') buf[o++] = *p++;
        if (!digitpart(&p, buf, &o, sizeof buf)) return -1;
    }
    if (*p || o + 1 >= sizeof buf) return -1;
    buf[o] = '\0';
    *out = strtod(buf, &end);
    return *end ? -1 : 0;
}

/* ---- csv ---------------------------------------------------------------------------------- */

enum { START_RECORD, START_FIELD, IN_FIELD, IN_QUOTED, QUOTE_IN_QUOTED, EAT_CRNL };
#define EOL (-2)

typedef struct {
    char *buf;    /* fields of the current record, each NUL-terminated */
    size_t len, cap;
    size_t *start; /* offset of each field in buf */
    size_t nf, capf;
    size_t field_len;
    int state;
} Record;

static int add_char(Record *r, char ch)
{
    if (r->len + 2 > r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 256;
        char *b = (char *)realloc(r->buf, cap);
        if (!b) return -1;
        r->buf = b;
        r->cap = cap;
    }
    r->buf[r->len++] = ch;
    r->field_len++;
    return 0;
}

static int save_field(Record *r)
{
    if (r->nf + 1 > r->capf) {
        size_t cap = r->capf ? 2 * r->capf : 16;
        size_t *s = (size_t *)realloc(r->start, cap * sizeof(size_t));
        if (!s) return -1;
        r->start = s;
        r->capf = cap;
    }
    if (r->len + 1 > r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 256;
        char *b = (char *)realloc(r->buf, cap);
        if (!b) return -1;
        r->buf = b;
        r->cap = cap;
    }
    r->start[r->nf++] = r->len - r->field_len;
    r->buf[r->len++] = '\0';
    r->field_len = 0;
    return 0;
}

/* one character (or EOL after each line) through the state machine of CPython's _csv.c with
 * delimiter ',', quotechar '"', doublequote, no escapechar, strict = False */
static int process(Record *r, int c)
{
    int nl = c == '\n' || c == '\r' || c == EOL;
    switch (r->state) {
    case START_RECORD:
        if (c == EOL) return 0;
        if (c == '\n' || c == '\r') {
            r->state = EAT_CRNL;
            return 0;
        }
        r->state = START_FIELD;
        /* fall through */
    case START_FIELD:
        if (nl) {
            r->state = c == EOL ? START_RECORD : EAT_CRNL;
            return save_field(r);
        }
        if (c == '"') {
            r->state = IN_QUOTED;
            return 0;
        }
        if (c == ',') return save_field(r);
        r->state = IN_FIELD;
        return add_char(r, (char)c);
    case IN_FIELD:
        if (nl) {
            r->state = c == EOL ? START_RECORD : EAT_CRNL;
            return save_field(r);
        }
        if (c == ',') {
            r->state = START_FIELD;
            return save_field(r);
        }
        return add_char(r, (char)c);
    case IN_QUOTED:
        if (c == EOL) return 0;
        if (c == '"') {
            r->state = QUOTE_IN_QUOTED;
            return 0;
        }
        return add_char(r, (char)c);
    case QUOTE_IN_QUOTED:
        if (c == '"') {
            r->state = IN_QUOTED;
            return add_char(r, '"');
        }
        if (c == ',') {
            r->state = START_FIELD;
            return save_field(r);
        }
        if (nl) {
            r->state = c == EOL ? START_RECORD : EAT_CRNL;
            return save_field(r);
        }
        r->state = IN_FIELD;
        return add_char(r, (char)c);
    default: /* EAT_CRNL */
        if (c == EOL) r->state = START_RECORD;
        return 0;
    }
}

static char *strip(char *s)
{
    char *e;
    while (*s && strchr(" \t\n\r\v\f\x1c\x1d\x1e\x1f", *s)) s++;
    e = s + strlen(s);
    while (e > s && strchr(" \t\n\r\v\f\x1c\x1d\x1e\x1f", e[-1])) *--e = '\0';
    return s;
}

typedef struct {
    NewtInstance *inst;
    const char *parameter, *path;
    char qpath[1100];
    size_t ncols;
    const char *const *names;
    NewtRowCheck check;
    NewtTable *table;
    long index[NEWT_TABLE_MAX_COLUMNS]; /* field index of each column (-1: none) */
    int have_header;
    long row_no;
    size_t cap;
} Reader;

static int bad_file(Reader *rd, const char *fmt, const char *a, const char *b, const char *c)
{
    char reason[2048];
    snprintf(reason, sizeof reason, fmt, a, b, c);
    newt_error(rd->inst, "parameter '%s' = %s is invalid: %s", rd->parameter, rd->qpath, reason);
    return -1;
}

static int header(Reader *rd, Record *r)
{
    char joined[1024] = "";
    size_t j, k, o = 0;
    for (k = 0; k < r->nf; k++) {
        char *name = strip(r->buf + r->start[k]);
        memmove(r->buf + r->start[k], name, strlen(name) + 1);
        o += (size_t)snprintf(joined + o, o < sizeof joined ? sizeof joined - o : 0, "%s%s",
                              k ? ", " : "", r->buf + r->start[k]);
        if (o >= sizeof joined) o = sizeof joined - 1;
    }
    for (j = 0; j < rd->ncols; j++) {
        rd->index[j] = -1;
        for (k = 0; k < r->nf; k++) /* dict(zip(...)): the last column of that name wins */
            if (strcmp(r->buf + r->start[k], rd->names[j]) == 0) rd->index[j] = (long)k;
        if (rd->index[j] < 0)
            return bad_file(rd, "has no column '%s' (header: %s)%s", rd->names[j],
                            joined[0] ? joined : "none", "");  /* ', '.join(h) or 'none' */
    }
    rd->have_header = 1;
    return 0;
}

static int data_row(Reader *rd, Record *r)
{
    NewtTable *t = rd->table;
    double vals[NEWT_TABLE_MAX_COLUMNS], prev[NEWT_TABLE_MAX_COLUMNS];
    size_t j;
    if (r->nf == 0) return 0; /* DictReader skips blank lines */
    rd->row_no++;
    for (j = 0; j < rd->ncols; j++) {
        long k = rd->index[j];
        char *txt = k < (long)r->nf ? strip(r->buf + r->start[k]) : (char *)"";
        char q[600], row[32];
        sprintf(row, "%ld", rd->row_no);
        if (newt_parse_float(txt, &vals[j]) != 0)
            return bad_file(rd, "row %s, column '%s': %s is not a number", row, rd->names[j],
                            newt_repr_str(txt, q, sizeof q));
        if (!isfinite(vals[j]))
            return bad_file(rd, "row %s, column '%s': %s is not finite", row, rd->names[j],
                            newt_repr_str(txt, q, sizeof q));
    }
    if (t->n)
        for (j = 0; j < rd->ncols; j++) prev[j] = t->col[j][t->n - 1];
    if (rd->check && rd->check(rd->inst, rd->parameter, rd->path, rd->row_no, vals,
                               t->n ? prev : NULL) != 0)
        return -1;
    if (t->n == rd->cap) {
        size_t cap = rd->cap ? 2 * rd->cap : 64;
        for (j = 0; j < rd->ncols; j++) {
            double *c = (double *)realloc(t->col[j], cap * sizeof(double));
            if (!c) {
                newt_error(rd->inst, "out of memory reading %s", rd->path);
                return -1;
            }
            t->col[j] = c;
        }
        rd->cap = cap;
    }
    for (j = 0; j < rd->ncols; j++) t->col[j][t->n] = vals[j];
    t->n++;
    return 0;
}

static int record(Reader *rd, Record *r)
{
    int rc = rd->have_header ? data_row(rd, r) : header(rd, r);
    r->len = r->nf = r->field_len = 0;
    return rc;
}

static int parse(Reader *rd, FILE *fh, Record *r)
{
    int c, line = 0; /* characters in the current line */
    while ((c = fgetc(fh)) != EOF) {
        if (c == '\0') c = 0xff; /* kept in the text (never valid UTF-8): repr shows \x00 */
        if (r->field_len >= FIELD_LIMIT) {
            newt_error(rd->inst, "field larger than field limit (%d)", FIELD_LIMIT);
            return -1;
        }
        if (process(r, c) != 0) goto oom;
        line = 1;
        if (c == '\r') {
            int d = fgetc(fh);
            if (d == '\n') {
                if (process(r, d) != 0) goto oom;
            } else if (d != EOF) {
                ungetc(d, fh);
            }
        }
        if (c == '\n' || c == '\r') {
            line = 0;
            if (process(r, EOL) != 0) goto oom;
            if (r->state == START_RECORD && record(rd, r) != 0) return -1;
        }
    }
    if (line) {
        if (process(r, EOL) != 0) goto oom;
        if (r->state == START_RECORD) return record(rd, r);
    }
    if (r->state != START_RECORD && (r->field_len != 0 || r->state == IN_QUOTED)) {
        if (save_field(r) != 0) goto oom;
        return record(rd, r);
    }
    if (!rd->have_header && r->nf == 0) return record(rd, r); /* empty file: no header */
    return 0;
oom:
    newt_error(rd->inst, "out of memory reading %s", rd->path);
    return -1;
}

int newt_table_read_csv(NewtInstance *inst, const char *parameter, const char *path,
                        size_t ncols, const char *const names[], NewtRowCheck check,
                        NewtTable *table)
{
    Reader rd;
    Record r;
    FILE *fh;
    int rc;

    memset(table, 0, sizeof *table);
    memset(&rd, 0, sizeof rd);
    memset(&r, 0, sizeof r);
    rd.inst = inst;
    rd.parameter = parameter;
    rd.path = path;
    rd.ncols = ncols < NEWT_TABLE_MAX_COLUMNS ? ncols : NEWT_TABLE_MAX_COLUMNS;
    rd.names = names;
    rd.check = check;
    rd.table = table;
    rd.row_no = 1; /* the header is row 1 (enumerate(reader, start=2)) */
    table->ncols = rd.ncols;
    newt_repr_str(path, rd.qpath, sizeof rd.qpath);
    fh = fopen(path, "rb");
    if (!fh) return bad_file(&rd, "cannot be read: %s%s%s", strerror(errno), "", "");
    rc = parse(&rd, fh, &r);
    fclose(fh);
    free(r.buf);
    free(r.start);
    if (rc == 0 && !rd.have_header) /* only reached for an empty file */
        rc = bad_file(&rd, "has no column '%s' (header: none)%s%s", names[0], "", "");
    if (rc == 0 && table->n == 0) rc = bad_file(&rd, "has no data rows%s%s%s", "", "", "");
    if (rc != 0) newt_table_free(table);
    return rc;
}

void newt_table_free(NewtTable *table)
{
    size_t j;
    for (j = 0; j < NEWT_TABLE_MAX_COLUMNS; j++) {
        free(table->col[j]);
        table->col[j] = NULL;
    }
    table->n = 0;
    table->hint = 0;
}

size_t newt_table_interval(NewtTable *table, double x)
{
    const double *t = table->col[0];
    size_t i = table->hint, lo = 0, hi = table->n;
    if (i + 1 < table->n && t[i] <= x && x < t[i + 1]) return i;
    while (lo < hi) { /* bisect_right */
        size_t mid = (lo + hi) / 2;
        if (x < t[mid]) hi = mid;
        else lo = mid + 1;
    }
    i = lo ? lo - 1 : 0;
    if (i + 1 >= table->n) i = table->n >= 2 ? table->n - 2 : 0; /* NaN: stays in range */
    table->hint = i;
    return i;
}

double newt_table_eval(NewtTable *table, size_t j, double x)
{
    const double *t = table->col[0], *y = table->col[j];
    size_t n = table->n, i;
    double w;
    if (x <= t[0]) return y[0];
    if (x >= t[n - 1]) return y[n - 1];
    i = newt_table_interval(table, x);
    w = (x - t[i]) / (t[i + 1] - t[i]);
    return y[i] + w * (y[i + 1] - y[i]);
}
