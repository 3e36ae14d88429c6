/*
 * MATLAB recordings (.mat, level 5 and the HDF5-based 7.3) through
 * libmatio; this is the only file that includes <matio.h>.
 *
 * One numeric vector (or one column of a matrix, samples down the rows) is
 * a recording.  libmatio lists the variables, chooses them and reads the
 * scalars.  The samples of a level-5 file are read by the small reader
 * below, not by Mat_VarReadData: libmatio inflates a compressed variable
 * again from its start for every slab (quadratic time: 4 s for a million
 * samples, over a minute for 20 million zeros), and it fills a slab past
 * the end of a truncated file with whatever its buffer held (issue 24).
 * The reader checks every size the file declares against the bytes
 * present, inflates a compressed variable once, as a stream (zlib, used
 * in this file only), and reads in blocks, so that time is linear and
 * memory does not grow with the length.  7.3 files (HDF5) are read by
 * libmatio in blocks.  The sample rate comes from the caller
 * (--rate), a named scalar variable (--rate-variable), or the one scalar
 * variable named like a rate (fs, Fs, rate, sample_rate, ...).  Whenever a
 * choice is not unique the message lists the variables: name, class and
 * dimensions, so that the user can name the right one.
 */
#define _POSIX_C_SOURCE 200809L
#include "io/recording_impl.h"
#include "dynlib/dynlib.h"

#include <errno.h>
#include <stdint.h>
#include <sys/stat.h>
#include <sys/types.h>

#include <hdf5.h>
#include <math.h>
#include <matio.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <zlib.h>

/* libmatio is loaded when the first MAT file is opened (src/dynlib): it
 * brings HDF5, libcurl, GnuTLS and Kerberos with it, which cost every run
 * of the programs 10 ms of CPU time at start whether it read a MAT file or
 * not (docs/benchmarks.md, issue 23 item 10).  The pointers have the
 * prototypes of matio.h and hdf5.h, and the soname is the one the build
 * linked against (the Makefile's TD_MATIO_SONAME), so the ABI is the one
 * these headers describe.  The table is written once, by
 * td_dynlib_ensure under mio_lib's lock, and read only after. */
#ifndef TD_MATIO_SONAME
#error "TD_MATIO_SONAME must name libmatio's soname (the Makefile passes it)"
#endif
static struct {
    __typeof__(Mat_Close) *Mat_Close;
    __typeof__(Mat_GetVersion) *Mat_GetVersion;
    __typeof__(Mat_Open) *Mat_Open;
    __typeof__(Mat_Rewind) *Mat_Rewind;
    __typeof__(Mat_VarFree) *Mat_VarFree;
    __typeof__(Mat_VarRead) *Mat_VarRead;
    __typeof__(Mat_VarReadData) *Mat_VarReadData;
    __typeof__(Mat_VarReadInfo) *Mat_VarReadInfo;
    __typeof__(Mat_VarReadNextInfo) *Mat_VarReadNextInfo;
    __typeof__(H5Eset_auto2) *H5Eset_auto2; /* optional: HDF5 may be absent */
} mio;
static const td_dynlib_symbol mio_syms[] = {
    TD_DYNLIB_SYM(mio, Mat_Close),
    TD_DYNLIB_SYM(mio, Mat_GetVersion),
    TD_DYNLIB_SYM(mio, Mat_Open),
    TD_DYNLIB_SYM(mio, Mat_Rewind),
    TD_DYNLIB_SYM(mio, Mat_VarFree),
    TD_DYNLIB_SYM(mio, Mat_VarRead),
    TD_DYNLIB_SYM(mio, Mat_VarReadData),
    TD_DYNLIB_SYM(mio, Mat_VarReadInfo),
    TD_DYNLIB_SYM(mio, Mat_VarReadNextInfo),
    {"H5Eset_auto2", true, &mio.H5Eset_auto2, sizeof mio.H5Eset_auto2},
};
static td_dynlib mio_lib = TD_DYNLIB_INIT(TD_MATIO_SONAME, "reading MAT files", "libmatio11", mio_syms);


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
    mio.Mat_Rewind(mat);
    matvar_t *v;
    while ((v = mio.Mat_VarReadNextInfo(mat)) != NULL) {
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
        mio.Mat_VarFree(v);
    }
    mio.Mat_Rewind(mat);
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


/* ---- the level-5 data reader ------------------------------------------
 *
 * Layout (MathWorks, "MAT-File Format", R2024a, chapter 1): a 128-byte
 * header whose bytes 126-127 read "IM" when the file is little-endian,
 * then data elements, each an 8-byte tag (type, size in bytes) and its
 * data padded to 8 bytes; a tag whose upper 16 bits are not 0 is a small
 * element (size in them, up to 4 data bytes in the tag itself).  A
 * variable is a miMATRIX (14) element holding array flags, dimensions,
 * name and the real part, or a miCOMPRESSED (15) element holding such a
 * miMATRIX deflated with zlib. */

enum { MI_INT8 = 1, MI_UINT8, MI_INT16, MI_UINT16, MI_INT32, MI_UINT32, MI_SINGLE,
       MI_DOUBLE = 9, MI_INT64 = 12, MI_UINT64, MI_MATRIX, MI_COMPRESSED };

/* Compressed bytes fed to inflate per call. */
#define MAT5_ZIN 65536

typedef struct mat5 {
    FILE *f;
    const char *path;
    int swap;                 /* the file's byte order is not ours        */
    int compressed;
    z_stream z;
    int z_live;
    unsigned char *zin;
    uint64_t zleft;           /* compressed bytes not yet fed              */
    uint64_t left;            /* bytes left in the current miMATRIX        */
    int type;                 /* stored type of the samples                */
    size_t esize;
    unsigned char small[8];   /* data of a small element                   */
    size_t nsmall, small_pos;
    uint64_t count;           /* values of the variable                    */
    unsigned char *raw;       /* MAT_BLOCK * 8                             */
} mat5;

static uint32_t get32(const mat5 *m, const unsigned char *b)
{
    uint32_t v;
    memcpy(&v, b, 4);
    if (m->swap)
        v = (v >> 24) | ((v >> 8) & 0xFF00u) | ((v << 8) & 0xFF0000u) | (v << 24);
    return v;
}

static size_t mi_size(int type)
{
    switch (type) {
    case MI_INT8: case MI_UINT8: return 1;
    case MI_INT16: case MI_UINT16: return 2;
    case MI_INT32: case MI_UINT32: case MI_SINGLE: return 4;
    case MI_DOUBLE: case MI_INT64: case MI_UINT64: return 8;
    default: return 0;
    }
}

/* n bytes of the current miMATRIX (inflated when compressed).  0 when
 * they are all there, -1 when the file (or its compressed stream) ends
 * first, -2 for a damaged compressed stream. */
static int m5_get(mat5 *m, void *buf, size_t n)
{
    if ((uint64_t)n > m->left)
        return -1;
    if (!m->compressed) {
        if (fread(buf, 1, n, m->f) != n)
            return -1;
        m->left -= n;
        return 0;
    }
    m->z.next_out = buf;
    m->z.avail_out = (uInt)n;
    while (m->z.avail_out > 0) {
        if (m->z.avail_in == 0) {
            if (m->zleft == 0)
                return -1;
            size_t k = m->zleft < MAT5_ZIN ? (size_t)m->zleft : MAT5_ZIN;
            if (fread(m->zin, 1, k, m->f) != k)
                return -1;
            m->zleft -= k;
            m->z.next_in = m->zin;
            m->z.avail_in = (uInt)k;
        }
        int zr = inflate(&m->z, Z_NO_FLUSH);
        if (zr == Z_STREAM_END && m->z.avail_out > 0)
            return -1;
        if (zr != Z_OK && zr != Z_STREAM_END && !(zr == Z_BUF_ERROR && m->z.avail_in == 0))
            return -2;
    }
    m->left -= n;
    return 0;
}

/* Skip n bytes of the current miMATRIX. */
static int m5_skip(mat5 *m, uint64_t n)
{
    if (!m->compressed) {
        if (n > m->left || fseeko(m->f, (off_t)n, SEEK_CUR) != 0)
            return -1;
        m->left -= n;
        return 0;
    }
    unsigned char junk[4096];
    while (n > 0) {
        size_t k = n < sizeof junk ? (size_t)n : sizeof junk;
        int r = m5_get(m, junk, k);
        if (r != 0)
            return r;
        n -= k;
    }
    return 0;
}

/* A sub-element's tag: its type and size; a small element's data goes to
 * m->small.  Padding of the element before it is the caller's. */
static int m5_tag(mat5 *m, int *type, uint64_t *size)
{
    unsigned char t[8];
    int r = m5_get(m, t, 8);
    if (r != 0)
        return r;
    uint32_t a = get32(m, t);
    m->nsmall = 0;
    if (a >> 16) {
        *type = (int)(a & 0xFFFF);
        *size = a >> 16;
        if (*size > 4)
            return -3;
        memcpy(m->small, t + 4, 4);
        m->nsmall = (size_t)*size;
        m->small_pos = 0;
    } else {
        *type = (int)a;
        *size = get32(m, t + 4);
    }
    return 0;
}

static uint64_t pad8(uint64_t n) { return (8 - n % 8) % 8; }

static td_status m5_fail(mat5 *m, int r, const char *what, td_error *err)
{
    return td_error_set(err, TD_EFORMAT,
                        r == -2   ? "%s: %s: the compressed data is damaged"
                        : r == -3 ? "%s: %s: malformed element tag"
                                  : "%s: %s: the file ends before the data it declares "
                                    "(truncated)",
                        m->path, what);
}

static void m5_end_element(mat5 *m)
{
    if (m->z_live)
        inflateEnd(&m->z);
    m->z_live = 0;
}

static void mat5_free(mat5 *m)
{
    if (m == NULL)
        return;
    m5_end_element(m);
    if (m->f)
        fclose(m->f);
    free(m->zin);
    free(m->raw);
    free(m);
}

/* Read the array flags, dimensions and name of the miMATRIX at hand.
 * *match 1 when its name is name; then dims[0..1] are its dimensions. */
static td_status m5_header(mat5 *m, const char *name, int *match, uint64_t dims[2],
                           td_error *err)
{
    int type;
    uint64_t size;
    int r;
    *match = 0;
    if ((r = m5_tag(m, &type, &size)) != 0 || type != MI_UINT32 || size != 8 ||
        (r = m5_skip(m, 8)) != 0)
        return m5_fail(m, r, "array flags", err);
    if ((r = m5_tag(m, &type, &size)) != 0 || type != MI_INT32 || size < 8 || size % 4)
        return m5_fail(m, r ? r : -3, "dimensions", err);
    uint64_t rank = size / 4, prod = 1;
    for (uint64_t i = 0; i < rank; i++) {
        unsigned char b[4];
        if ((r = m5_get(m, b, 4)) != 0)
            return m5_fail(m, r, "dimensions", err);
        uint64_t d = get32(m, b);
        if (i < 2)
            dims[i] = d;
        if (d != 0 && prod > UINT64_MAX / 8 / d)
            return td_error_set(err, TD_EFORMAT, "%s: a variable declares more values than "
                                                 "any file can hold",
                                m->path);
        prod *= d;
    }
    if (rank != 2)
        return TD_OK; /* not a vector or matrix: never the signal */
    if ((r = m5_skip(m, pad8(size))) != 0)
        return m5_fail(m, r, "dimensions", err);
    if ((r = m5_tag(m, &type, &size)) != 0 || type != MI_INT8)
        return m5_fail(m, r ? r : -3, "variable name", err);
    char nm[64];
    size_t nl = size < sizeof nm ? (size_t)size : sizeof nm - 1;
    if (m->nsmall) {
        memcpy(nm, m->small, m->nsmall);
        nl = m->nsmall;
    } else {
        if ((r = m5_get(m, nm, nl)) != 0 || (r = m5_skip(m, size - nl + pad8(size))) != 0)
            return m5_fail(m, r, "variable name", err);
    }
    nm[nl] = '\0';
    *match = strcmp(nm, name) == 0 && strlen(name) == nl;
    m->count = prod;
    return TD_OK;
}

/* Find the variable name, check its declared sizes against the bytes
 * present and stand at its value (channel - 1) * rows of the real part. */
/* A reader on path (m zeroed by the caller): buffers, the file, its
 * header and byte order; *fsize the file's size. */
static td_status mat5_start(mat5 *m, const char *path, uint64_t *fsize, td_error *err)
{
    m->path = path;
    m->zin = malloc(MAT5_ZIN);
    m->raw = malloc(MAT_BLOCK * 8);
    m->f = fopen(path, "rb");
    if (!m->zin || !m->raw)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    if (!m->f)
        return td_error_set(err, TD_EIO, "%s: cannot open: %s", path, strerror(errno));
    unsigned char head[128];
    struct stat st;
    if (fread(head, 1, 128, m->f) != 128 || fstat(fileno(m->f), &st) != 0)
        return td_error_set(err, TD_EFORMAT, "%s: shorter than a MAT file's header", path);
    m->swap = !(head[126] == 'I' && head[127] == 'M');
    /* Our own byte order: "IM" read as bytes means little-endian. */
    const uint16_t one = 1;
    unsigned char lo;
    memcpy(&lo, &one, 1);
    if (!lo)
        m->swap = !m->swap;
    *fsize = (uint64_t)st.st_size;
    return TD_OK;
}

/* Walk the file's elements, checking each one's size against the file and
 * each variable's header (flags, dimensions, name) against its element.
 * name NULL: the whole file, TD_OK when every element holds.  Otherwise
 * stop at the variable name (rows x cols, read from column channel),
 * standing at its first value. */
static td_status mat5_walk(mat5 *m, uint64_t fsize, const char *name, size_t rows, size_t cols,
                           int channel, td_error *err)
{
    uint64_t off = 128;
    while (off + 8 <= fsize) {
        unsigned char t[8];
        if (fseeko(m->f, (off_t)off, SEEK_SET) != 0 || fread(t, 1, 8, m->f) != 8)
            break;
        uint32_t type = get32(m, t), size = get32(m, t + 4);
        if (type >> 16)
            return td_error_set(err, TD_EFORMAT, "%s: byte %llu: malformed element tag", m->path,
                                (unsigned long long)off);
        uint64_t end = off + 8 + size + (type == MI_COMPRESSED ? 0 : pad8(size));
        if (off + 8 + (uint64_t)size > fsize)
            return td_error_set(err, TD_EFORMAT,
                                "%s: byte %llu: an element declares %lu bytes, only %llu are "
                                "present (truncated file)",
                                m->path, (unsigned long long)off, (unsigned long)size,
                                (unsigned long long)(fsize - off - 8));
        if (type == MI_MATRIX || type == MI_COMPRESSED) {
            m->compressed = type == MI_COMPRESSED;
            int zr = 0;
            if (m->compressed) {
                memset(&m->z, 0, sizeof m->z);
                if (inflateInit(&m->z) != Z_OK)
                    return td_error_set(err, TD_ENOMEM, "%s: out of memory", m->path);
                m->z_live = 1;
                m->zleft = size;
                m->left = UINT64_MAX;
                int it;
                uint64_t is;
                zr = m5_tag(m, &it, &is);
                if (zr == 0 && it != MI_MATRIX)
                    zr = -4; /* another kind of element, compressed */
                m->left = is;
            } else {
                m->left = size;
            }
            int match = 0;
            uint64_t dims[2] = {0, 0};
            if (zr == 0) {
                td_status s = m5_header(m, name != NULL ? name : "", &match, dims, err);
                if (s != TD_OK)
                    return s;
            } else if (zr != -4) {
                return m5_fail(m, zr, "compressed element", err);
            }
            if (match && name != NULL) {
                if (dims[0] != rows || dims[1] != cols)
                    return td_error_set(err, TD_EFORMAT,
                                        "%s: \"%s\" declares %llux%llu values where its header "
                                        "reads %zux%zu",
                                        m->path, name, (unsigned long long)dims[0],
                                        (unsigned long long)dims[1], rows, cols);
                int dt;
                uint64_t ds;
                int rr = m5_tag(m, &dt, &ds);
                if (rr != 0)
                    return m5_fail(m, rr, "real part", err);
                m->type = dt;
                m->esize = mi_size(dt);
                if (m->esize == 0)
                    return td_error_set(err, TD_EFORMAT, "%s: \"%s\": stored type %d is not a "
                                                         "numeric type",
                                        m->path, name, dt);
                if (ds / m->esize < m->count || ds > m->left + m->nsmall)
                    return td_error_set(
                        err, TD_EFORMAT,
                        "%s: \"%s\" declares %llux%llu = %llu values, but its data holds %llu "
                        "(%s)",
                        m->path, name, (unsigned long long)dims[0], (unsigned long long)dims[1],
                        (unsigned long long)m->count,
                        (unsigned long long)((ds > m->left + m->nsmall ? m->left : ds) /
                                             m->esize),
                        ds > m->left + m->nsmall ? "the element ends first: truncated file"
                                                 : "declared dimensions exceed the data");
                /* Samples down the rows: channel c starts (c - 1) * rows
                 * values in (column-major storage). */
                uint64_t first = rows == 1 ? 0 : (uint64_t)(channel - 1) * rows;
                if (m->nsmall) {
                    m->small_pos = (size_t)first * m->esize;
                    return TD_OK;
                }
                int sk = m5_skip(m, first * m->esize);
                if (sk != 0)
                    return m5_fail(m, sk, "data", err);
                return TD_OK;
            }
            m5_end_element(m);
        }
        off = end;
    }
    if (name == NULL)
        return TD_OK;
    return td_error_set(err, TD_EFORMAT, "%s: no data element for \"%s\" (damaged file)",
                        m->path, name);
}

/* The whole file checked before libmatio reads it: libmatio allocates what
 * a header declares (2 GB for a 179-byte file, found by fuzz_mat_recording)
 * before it finds that the bytes are not there. */
static td_status mat5_check(const char *path, td_error *err)
{
    mat5 m;
    memset(&m, 0, sizeof m);
    uint64_t fsize = 0;
    td_status s = mat5_start(&m, path, &fsize, err);
    if (s == TD_OK)
        s = mat5_walk(&m, fsize, NULL, 0, 0, 1, err);
    m5_end_element(&m);
    if (m.f)
        fclose(m.f);
    free(m.zin);
    free(m.raw);
    return s;
}

/* The reader of variable name for r. */
static td_status mat5_open(td_io_recording *r, const char *name, size_t rows, size_t cols,
                           td_error *err)
{
    mat5 *m = calloc(1, sizeof *m);
    if (m == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", r->path);
    r->mat5 = m;
    uint64_t fsize = 0;
    td_status s = mat5_start(m, r->path, &fsize, err);
    return s != TD_OK ? s : mat5_walk(m, fsize, name, rows, cols, r->info.channel, err);
}

static double mi_element(const mat5 *m, const unsigned char *b)
{
    unsigned char v[8];
    size_t n = m->esize;
    for (size_t i = 0; i < n; i++)
        v[i] = m->swap ? b[n - 1 - i] : b[i];
    switch (m->type) {
    case MI_INT8: { int8_t x; memcpy(&x, v, 1); return x; }
    case MI_UINT8: return v[0];
    case MI_INT16: { int16_t x; memcpy(&x, v, 2); return x; }
    case MI_UINT16: { uint16_t x; memcpy(&x, v, 2); return x; }
    case MI_INT32: { int32_t x; memcpy(&x, v, 4); return x; }
    case MI_UINT32: { uint32_t x; memcpy(&x, v, 4); return x; }
    case MI_SINGLE: { float x; memcpy(&x, v, 4); return x; }
    case MI_DOUBLE: { double x; memcpy(&x, v, 8); return x; }
    case MI_INT64: { int64_t x; memcpy(&x, v, 8); return (double)x; }
    case MI_UINT64: { uint64_t x; memcpy(&x, v, 8); return (double)x; }
    default: return NAN;
    }
}

/* k values into m->raw. */
static td_status mat5_block(td_io_recording *r, mat5 *m, size_t k, td_error *err)
{
    size_t n = k * m->esize;
    if (m->nsmall) {
        if (m->small_pos + n > m->nsmall)
            return m5_fail(m, -1, "data", err);
        memcpy(m->raw, m->small + m->small_pos, n);
        m->small_pos += n;
        return TD_OK;
    }
    int rr = m5_get(m, m->raw, n);
    if (rr != 0)
        return td_error_set(err, TD_EFORMAT,
                            rr == -2 ? "%s: \"%s\" sample %lld: the compressed data is damaged"
                                     : "%s: \"%s\" ends at sample %lld of the %lld its header "
                                       "declares (truncated file)",
                            r->path, ((matvar_t *)r->matvar)->name, (long long)r->mat_pos,
                            (long long)r->mat_len);
    return TD_OK;
}

/* The level of the MAT file at path as libmatio will take it: 5 or 7 (73)
 * when bytes 126-127 hold the endian mark and 124-125 the version 0x0100 or
 * 0x0200 (in either byte order; the descriptive text before is not looked
 * at, since libmatio does not look at it either), else 4, the level
 * libmatio then tries. */
static int mat_level(const char *path)
{
    unsigned char head[128];
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return 4;
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    if (n < 128 || !(memcmp(head + 126, "IM", 2) == 0 || memcmp(head + 126, "MI", 2) == 0))
        return 4;
    int le = head[126] == 'I';
    unsigned version = le ? (unsigned)head[124] | (unsigned)head[125] << 8
                          : (unsigned)head[125] | (unsigned)head[124] << 8;
    return version == 0x0100 ? 5 : version == 0x0200 ? 7 : 4;
}

/* A level-4 file checked before libmatio reads it: matrices one after the
 * other, each a 20-byte header (type MOPT, rows, columns, imaginary flag,
 * name length) and then the name and the data (MathWorks, "MAT-File
 * Format", level 4 chapter).  libmatio allocates what a header declares
 * before it finds the bytes missing (2 GB and 10 s for a 22-byte file,
 * found by fuzz_mat_recording); here each header's sizes must fit in the
 * bytes that follow it. */
static td_status mat4_check(const char *path, td_error *err)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return td_error_set(err, TD_EIO, "%s: cannot open: %s", path, strerror(errno));
    struct stat st;
    td_status s = TD_OK;
    if (fstat(fileno(f), &st) != 0) {
        fclose(f);
        return td_error_set(err, TD_EIO, "%s: cannot read: %s", path, strerror(errno));
    }
    uint64_t fsize = (uint64_t)st.st_size, off = 0;
    size_t nmat = 0;
    while (s == TD_OK && off < fsize) {
        unsigned char h[20];
        if (fsize - off < 20 || fseeko(f, (off_t)off, SEEK_SET) != 0 || fread(h, 1, 20, f) != 20) {
            s = td_error_set(err, TD_EFORMAT,
                             "%s: byte %llu: not a MAT file (neither a level 5 or 7.3 header "
                             "nor a whole level 4 matrix header)",
                             path, (unsigned long long)off);
            break;
        }
        uint32_t v[5];
        for (int i = 0; i < 5; i++)
            v[i] = (uint32_t)h[4 * i] | (uint32_t)h[4 * i + 1] << 8 |
                   (uint32_t)h[4 * i + 2] << 16 | (uint32_t)h[4 * i + 3] << 24;
        if (v[0] > 4052) /* not little-endian: the big-endian reading */
            for (int i = 0; i < 5; i++)
                v[i] = (uint32_t)h[4 * i + 3] | (uint32_t)h[4 * i + 2] << 8 |
                       (uint32_t)h[4 * i + 1] << 16 | (uint32_t)h[4 * i] << 24;
        /* MOPT: M (byte order) 0-4, O 0, P (precision) 0-5, T (type) 0-2. */
        unsigned mopt = v[0], m = mopt / 1000, o = mopt / 100 % 10, prec = mopt / 10 % 10,
                 t = mopt % 10;
        static const unsigned psize[6] = {8, 4, 4, 2, 2, 1};
        if (m > 4 || o != 0 || prec > 5 || t > 2 || v[3] > 1) {
            s = td_error_set(err, TD_EFORMAT,
                             "%s: byte %llu: not a MAT file (no level 5 or 7.3 header, and "
                             "not a level 4 matrix header: type %u)",
                             path, (unsigned long long)off, mopt);
            break;
        }
        uint64_t data = (uint64_t)v[1] * v[2] * psize[prec] * (v[3] ? 2u : 1u);
        uint64_t need = 20 + (uint64_t)v[4] + data;
        if (need > fsize - off) {
            s = td_error_set(err, TD_EFORMAT,
                             "%s: byte %llu: a level 4 matrix declares %llu bytes (%lux%lu), "
                             "only %llu are present (truncated or damaged file)",
                             path, (unsigned long long)off, (unsigned long long)need,
                             (unsigned long)v[1], (unsigned long)v[2],
                             (unsigned long long)(fsize - off));
            break;
        }
        off += need;
        nmat++;
    }
    fclose(f);
    if (s == TD_OK && nmat == 0)
        s = td_error_set(err, TD_ESHORT, "%s: empty MAT file", path);
    return s;
}

/* The value of the scalar variable name, read whole. */
static td_status read_scalar(mat_t *mat, const char *path, const char *name, double *v,
                             const char *list, td_error *err)
{
    matvar_t *m = mio.Mat_VarRead(mat, name);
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
    mio.Mat_VarFree(m);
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
    td_status ls = td_dynlib_ensure(&mio_lib, err);
    if (ls != TD_OK)
        return ls;
    /* HDF5 (under libmatio, for 7.3 files) prints its whole error stack
     * on standard error by default: 15 to 267 lines for a damaged file
     * (issue 24).  The library never prints; the failure comes back as a
     * message of ours.  The setting is HDF5's own process-wide one, and
     * turning its printing off is all we ever do with it. */
    if (mio.H5Eset_auto2 != NULL)
        mio.H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    {
        int level = mat_level(path);
        td_status cs = level == 5 ? mat5_check(path, err) : level == 4 ? mat4_check(path, err)
                                                                        : TD_OK;
        if (cs != TD_OK)
            return cs;
    }
    mat_t *mat = mio.Mat_Open(path, MAT_ACC_RDONLY);
    if (!mat)
        return td_error_set(err, TD_EFORMAT,
                            "%s: not a MAT file libmatio can read (damaged, or a level 4 or "
                            "HDF5 file it does not support)",
                            path);
    r->mat = mat;
    int ver = mio.Mat_GetVersion(mat);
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
        while ((v = mio.Mat_VarReadNextInfo(mat)) != NULL) {
            if (is_signal(v) && v->name) {
                count++;
                if (count == 1)
                    chosen = strdup(v->name);
            }
            mio.Mat_VarFree(v);
        }
        mio.Mat_Rewind(mat);
        if (count == 0 && list[0] == '\0') {
            /* Not one variable could be read: a damaged or truncated
             * file, not a file of the wrong content. */
            s = td_error_set(err, TD_EFORMAT,
                             "%s: no variable can be read (a damaged or truncated MAT file)",
                             path);
            goto out;
        }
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
    matvar_t *mv = mio.Mat_VarReadInfo(mat, chosen);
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
        while ((v = mio.Mat_VarReadNextInfo(mat)) != NULL) {
            if (is_scalar(v) && v->name && is_rate_name(v->name)) {
                if (count++ == 0)
                    snprintf(found, sizeof found, "%s", v->name);
            }
            mio.Mat_VarFree(v);
        }
        mio.Mat_Rewind(mat);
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
    /* The speed the file records, when exactly one scalar says so: a name
     * ending in RPM (case-insensitive), r/min.  Two or more, or a value
     * that is not a positive finite speed, record nothing we can trust. */
    {
        size_t count = 0;
        matvar_t *v;
        char found[sizeof r->speed_name] = "";
        while ((v = mio.Mat_VarReadNextInfo(mat)) != NULL) {
            size_t ln = v->name != NULL ? strlen(v->name) : 0;
            if (is_scalar(v) && ln >= 3 && strcasecmp(v->name + ln - 3, "rpm") == 0 &&
                count++ == 0)
                snprintf(found, sizeof found, "%s", v->name);
            mio.Mat_VarFree(v);
        }
        mio.Mat_Rewind(mat);
        double rpm = 0.0;
        if (count == 1 && read_scalar(mat, path, found, &rpm, list, NULL) == TD_OK &&
            isfinite(rpm) && rpm > 0.0 && rpm < 1e6) {
            snprintf(r->speed_name, sizeof r->speed_name, "%s", found);
            r->info.speed_hz = rpm / 60.0;
            r->info.speed_variable = r->speed_name;
        }
    }
    snprintf(r->format, sizeof r->format, "MAT%s %s",
             ver == MAT_FT_MAT73 ? "7.3" : ver == MAT_FT_MAT4 ? "4" : "5",
             class_name(mv->class_type));
    r->block = malloc(MAT_BLOCK * class_size(mv->class_type));
    if (!r->block) {
        s = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        goto out;
    }
    if (ver == MAT_FT_MAT5)
        s = mat5_open(r, mv->name, rows, cols, err);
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
        if (r->mat5 != NULL) {
            mat5 *m5 = r->mat5;
            if (mat5_block(r, m5, k, err) != TD_OK)
                return 0;
            for (size_t i = 0; i < k; i++) {
                double v = mi_element(m5, m5->raw + i * m5->esize);
                if (!isfinite(v))
                    return td_error_set(err, TD_ERANGE,
                                        "%s: \"%s\" sample %lld is NaN or infinite", r->path,
                                        mv->name, (long long)(r->mat_pos + (int64_t)i)),
                           0;
                x[got + i] = v * r->scale;
            }
            got += k;
            r->mat_pos += (int64_t)k;
            continue;
        }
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
        if (mio.Mat_VarReadData(mat, mv, r->block, start, stride, edge) != 0)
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
    mat5_free(r->mat5);
    r->mat5 = NULL;
    if (r->matvar)
        mio.Mat_VarFree(r->matvar);
    if (r->mat)
        mio.Mat_Close(r->mat);
    r->matvar = NULL;
    r->mat = NULL;
}
