/*
 * MATLAB recordings (.mat, level 5 and the HDF5-based 7.3) through
 * libmatio; this is the only file that includes <matio.h>.
 *
 * One numeric vector (or one column of a matrix, samples down the rows) is
 * a recording.  It is read in blocks with Mat_VarReadData, so that memory
 * does not grow with its length.  The sample rate comes from the caller
 * (--rate), a named scalar variable (--rate-variable), or the one scalar
 * variable named like a rate (fs, Fs, rate, sample_rate, ...).  Whenever a
 * choice is not unique the message lists the variables: name, class and
 * dimensions, so that the user can name the right one.
 */
#define _POSIX_C_SOURCE 200809L
#include "io/recording_impl.h"

#include <math.h>
#include <matio.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Samples read from the file per call. */
#define MAT_BLOCK 8192

/* Room for the list of variables in a message. */
#define MAT_LIST_MAX 1400

/* Names that mark a scalar as the sample rate (case-insensitive). */
static const char *const rate_names[] = {"fs", "fsamp", "rate", "sample_rate", "samplerate",
                                         "sampling_rate", "sr", "srate"};

int td_io_mat_sniff(const unsigned char *head, size_t n)
{
    /* Level 5 and 7.3 files open with a 116-byte text "MATLAB 5.0 MAT-file"
     * (or 7.3) and carry the version and endian mark at bytes 124-127. */
    return n >= 128 && memcmp(head, "MATLAB ", 7) == 0 &&
           (memcmp(head + 126, "IM", 2) == 0 || memcmp(head + 126, "MI", 2) == 0);
}

static const char *class_name(enum matio_classes c)
{
    switch (c) {
    case MAT_C_DOUBLE: return "double";
    case MAT_C_SINGLE: return "single";
    case MAT_C_INT8: return "int8";
    case MAT_C_UINT8: return "uint8";
    case MAT_C_INT16: return "int16";
    case MAT_C_UINT16: return "uint16";
    case MAT_C_INT32: return "int32";
    case MAT_C_UINT32: return "uint32";
    case MAT_C_INT64: return "int64";
    case MAT_C_UINT64: return "uint64";
    case MAT_C_CHAR: return "char";
    case MAT_C_STRUCT: return "struct";
    case MAT_C_CELL: return "cell";
    case MAT_C_SPARSE: return "sparse";
    default: return "other";
    }
}

static int is_numeric(const matvar_t *v)
{
    return v->class_type >= MAT_C_DOUBLE && v->class_type <= MAT_C_UINT64 && !v->isComplex &&
           !v->isLogical;
}

static size_t numel(const matvar_t *v)
{
    size_t n = 1;
    for (int i = 0; i < v->rank; i++)
        n *= v->dims[i];
    return n;
}

/* A vector or a matrix of samples down the rows: 2-D, numeric, > 1 value. */
static int is_signal(const matvar_t *v)
{
    return is_numeric(v) && v->rank == 2 && numel(v) > 1;
}

static int is_scalar(const matvar_t *v) { return is_numeric(v) && numel(v) == 1; }

static int is_rate_name(const char *name)
{
    for (size_t i = 0; i < sizeof rate_names / sizeof rate_names[0]; i++)
        if (strcasecmp(name, rate_names[i]) == 0)
            return 1;
    return 0;
}

/* "X097_DE_time (double 243938x1), X097RPM (double 1x1)" */
static void list_variables(mat_t *mat, char *buf, size_t cap)
{
    size_t used = 0;
    buf[0] = '\0';
    Mat_Rewind(mat);
    matvar_t *v;
    while ((v = Mat_VarReadNextInfo(mat)) != NULL) {
        char dims[64] = "";
        size_t dl = 0;
        for (int i = 0; i < v->rank && dl + 24 < sizeof dims; i++)
            dl += (size_t)snprintf(dims + dl, sizeof dims - dl, "%s%zu", i ? "x" : "", v->dims[i]);
        if (used + 4 < cap) {
            int w = snprintf(buf + used, cap - used, "%s%s (%s%s %s)", used ? ", " : "",
                             v->name ? v->name : "?", v->isComplex ? "complex " : "",
                             class_name(v->class_type), dims);
            if (w > 0)
                used += (size_t)w < cap - used ? (size_t)w : cap - used - 1;
        }
        Mat_VarFree(v);
    }
    Mat_Rewind(mat);
}

static double element(const void *data, enum matio_classes c, size_t i)
{
    switch (c) {
    case MAT_C_DOUBLE: return ((const double *)data)[i];
    case MAT_C_SINGLE: return ((const float *)data)[i];
    case MAT_C_INT8: return ((const mat_int8_t *)data)[i];
    case MAT_C_UINT8: return ((const mat_uint8_t *)data)[i];
    case MAT_C_INT16: return ((const mat_int16_t *)data)[i];
    case MAT_C_UINT16: return ((const mat_uint16_t *)data)[i];
    case MAT_C_INT32: return ((const mat_int32_t *)data)[i];
    case MAT_C_UINT32: return ((const mat_uint32_t *)data)[i];
    case MAT_C_INT64: return (double)((const mat_int64_t *)data)[i];
    case MAT_C_UINT64: return (double)((const mat_uint64_t *)data)[i];
    default: return NAN;
    }
}

static size_t class_size(enum matio_classes c)
{
    switch (c) {
    case MAT_C_DOUBLE: case MAT_C_INT64: case MAT_C_UINT64: return 8;
    case MAT_C_SINGLE: case MAT_C_INT32: case MAT_C_UINT32: return 4;
    case MAT_C_INT16: case MAT_C_UINT16: return 2;
    case MAT_C_INT8: case MAT_C_UINT8: return 1;
    default: return 0;
    }
}

/* The value of the scalar variable name, read whole. */
static td_status read_scalar(mat_t *mat, const char *path, const char *name, double *v,
                             const char *list, td_error *err)
{
    matvar_t *m = Mat_VarRead(mat, name);
    if (!m)
        return td_error_set(err, TD_EINVAL, "%s: no variable named \"%s\" (variables: %s)", path,
                            name, list);
    td_status s = TD_OK;
    if (!is_scalar(m) || !m->data)
        s = td_error_set(err, TD_EINVAL,
                         "%s: variable \"%s\" is not a numeric scalar, so it cannot be the "
                         "sample rate (variables: %s)",
                         path, name, list);
    else
        *v = element(m->data, m->class_type, 0);
    Mat_VarFree(m);
    return s;
}

td_status td_io_mat_open(td_io_recording *r, const td_io_recording_opts *opts, td_error *err)
{
    const char *path = r->path;
    r->info.frames = -1;
    if (opts->column)
        return td_error_set(err, TD_EINVAL,
                            "%s: a column only applies to CSV files; name a MAT variable with "
                            "--variable",
                            path);
    mat_t *mat = Mat_Open(path, MAT_ACC_RDONLY);
    if (!mat)
        return td_error_set(err, TD_EFORMAT,
                            "%s: not a MAT file libmatio can read (damaged, or a level 4 or "
                            "HDF5 file it does not support)",
                            path);
    r->mat = mat;
    int ver = Mat_GetVersion(mat);
    char *list = malloc(MAT_LIST_MAX);
    if (!list)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    list_variables(mat, list, MAT_LIST_MAX);
    td_status s = TD_OK;

    /* The signal variable. */
    char *chosen = NULL;
    if (opts->variable) {
        chosen = strdup(opts->variable);
    } else {
        size_t count = 0;
        matvar_t *v;
        while ((v = Mat_VarReadNextInfo(mat)) != NULL) {
            if (is_signal(v) && v->name) {
                count++;
                if (count == 1)
                    chosen = strdup(v->name);
            }
            Mat_VarFree(v);
        }
        Mat_Rewind(mat);
        if (count != 1) {
            free(chosen);
            chosen = NULL;
            s = td_error_set(err, TD_EINVAL,
                             count == 0 ? "%s: no numeric vector to read as a recording "
                                          "(variables: %s)"
                                        : "%s: several numeric vectors; choose one with "
                                          "--variable NAME (variables: %s)",
                             path, list);
            goto out;
        }
    }
    if (!chosen) {
        s = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        goto out;
    }
    matvar_t *mv = Mat_VarReadInfo(mat, chosen);
    if (!mv) {
        s = td_error_set(err, TD_EINVAL, "%s: no variable named \"%s\" (variables: %s)", path,
                         chosen, list);
        free(chosen);
        goto out;
    }
    r->matvar = mv;
    free(chosen);
    if (!is_signal(mv) || class_size(mv->class_type) == 0) {
        s = td_error_set(err, TD_EINVAL,
                         "%s: variable \"%s\" is not a real numeric vector or matrix "
                         "(variables: %s)",
                         path, mv->name, list);
        goto out;
    }
    /* A row vector is one channel; otherwise samples run down the rows
     * and each column is a channel. */
    size_t rows = mv->dims[0], cols = mv->dims[1];
    int row_vector = rows == 1;
    size_t nch = row_vector ? 1 : cols;
    int channel = opts->channel ? opts->channel : 1;
    if (channel < 1 || (size_t)channel > nch) {
        s = td_error_set(err, TD_EINVAL, "%s: channel %d out of range: \"%s\" has %zu column%s",
                         path, channel, mv->name, nch, nch == 1 ? "" : "s");
        goto out;
    }
    r->mat_len = (int64_t)(row_vector ? cols : rows);
    r->info.frames = r->mat_len;
    r->info.channels = (int)nch;
    r->info.channel = channel;
    r->info.column_name = mv->name;

    /* The sample rate. */
    double rate = opts->rate_hz;
    if (!(rate > 0) && opts->rate_variable) {
        s = read_scalar(mat, path, opts->rate_variable, &rate, list, err);
        if (s != TD_OK)
            goto out;
    } else if (!(rate > 0)) {
        size_t count = 0;
        char found[256] = "";
        matvar_t *v;
        while ((v = Mat_VarReadNextInfo(mat)) != NULL) {
            if (is_scalar(v) && v->name && is_rate_name(v->name)) {
                if (count++ == 0)
                    snprintf(found, sizeof found, "%s", v->name);
            }
            Mat_VarFree(v);
        }
        Mat_Rewind(mat);
        if (count != 1) {
            s = td_error_set(err, TD_EINVAL,
                             count == 0 ? "%s: no sample rate: give --rate HZ or name the "
                                          "scalar that holds it with --rate-variable NAME "
                                          "(variables: %s)"
                                        : "%s: several scalars could be the sample rate; name "
                                          "one with --rate-variable NAME (variables: %s)",
                             path, list);
            goto out;
        }
        s = read_scalar(mat, path, found, &rate, list, err);
        if (s != TD_OK)
            goto out;
    }
    if (!isfinite(rate) || !(rate > 0)) {
        s = td_error_set(err, TD_EINVAL, "%s: the sample rate variable holds %g; it must be > 0",
                         path, rate);
        goto out;
    }
    r->info.sample_rate_hz = rate;
    snprintf(r->format, sizeof r->format, "MAT%s %s", ver == MAT_FT_MAT73 ? "7.3" : "5",
             class_name(mv->class_type));
    r->block = malloc(MAT_BLOCK * class_size(mv->class_type));
    if (!r->block)
        s = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
out:
    free(list);
    return s;
}

size_t td_io_mat_read(td_io_recording *r, double *x, size_t n, td_error *err)
{
    mat_t *mat = r->mat;
    matvar_t *mv = r->matvar;
    size_t got = 0;
    int row_vector = mv->dims[0] == 1;
    while (got < n && r->mat_pos < r->mat_len) {
        size_t k = n - got;
        if (k > MAT_BLOCK)
            k = MAT_BLOCK;
        if ((int64_t)k > r->mat_len - r->mat_pos)
            k = (size_t)(r->mat_len - r->mat_pos);
        int start[2], stride[2] = {1, 1}, edge[2];
        if (row_vector) {
            start[0] = 0;
            start[1] = (int)r->mat_pos;
            edge[0] = 1;
            edge[1] = (int)k;
        } else {
            start[0] = (int)r->mat_pos;
            start[1] = r->info.channel - 1;
            edge[0] = (int)k;
            edge[1] = 1;
        }
        if (Mat_VarReadData(mat, mv, r->block, start, stride, edge) != 0)
            return td_error_set(err, TD_EFORMAT, "%s: cannot read \"%s\" at sample %lld",
                                r->path, mv->name, (long long)r->mat_pos),
                   0;
        for (size_t i = 0; i < k; i++) {
            double v = element(r->block, mv->class_type, i);
            if (!isfinite(v))
                return td_error_set(err, TD_ERANGE, "%s: \"%s\" sample %lld is NaN or infinite",
                                    r->path, mv->name, (long long)(r->mat_pos + (int64_t)i)),
                       0;
            x[got + i] = v * r->scale;
        }
        got += k;
        r->mat_pos += (int64_t)k;
    }
    return got;
}

void td_io_mat_close(td_io_recording *r)
{
    if (r->matvar)
        Mat_VarFree(r->matvar);
    if (r->mat)
        Mat_Close(r->mat);
    r->matvar = NULL;
    r->mat = NULL;
}
