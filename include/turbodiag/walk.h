/*
 * Finding the recordings under files and folders (diagnose scan).
 *
 * td_walk_alloc() makes an empty list; td_walk_add() adds one path as the
 * user named it: a folder is searched recursively (names sorted at each
 * level, hidden names skipped), a regular file is taken whatever its name.
 * Each file and each folder is taken once: both are identified by device and
 * inode, so a hard link, a second path given on the command line or a
 * symbolic link back into the tree yields nothing new.
 *
 * Symbolic links met inside a folder are not followed unless
 * td_walk_options.follow_links is set, so that by default the search never
 * leaves the tree it was given; a link named on the command line is always
 * followed.  With links followed, loops end because a folder already
 * searched is never searched again.
 *
 * Nothing but folders is ever opened, and folders only with O_DIRECTORY and
 * O_NONBLOCK (and O_NOFOLLOW unless links are followed): a FIFO, socket or
 * device found in a folder (even one named x.wav) is listed as skipped with
 * a message, and one named on the command line as failed, never opened,
 * since opening a FIFO blocks until a writer comes.
 *
 * The list owns its entries; td_walk_free() frees it (NULL-safe).  The
 * library prints nothing: the caller shows the skipped entries' messages.
 */
#ifndef TURBODIAG_WALK_H
#define TURBODIAG_WALK_H

#include <stdbool.h>
#include <stddef.h>

#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum td_walk_kind {
    TD_WALK_RECORDING, /* a regular file to analyse                          */
    TD_WALK_SKIPPED,   /* not a regular file (FIFO, socket, device) or a
                        * broken link inside a folder: left alone, message   */
    TD_WALK_FAILED     /* a path named by the user that cannot be analysed,
                        * or a folder that cannot be read: code and message  */
} td_walk_kind;

typedef struct td_walk_entry {
    td_walk_kind kind;
    char *path;       /* as reached: the given path, then "/name" per level */
    td_status code;   /* TD_OK for recordings and skipped entries          */
    char *message;    /* NULL for recordings; names the path otherwise     */
} td_walk_entry;

typedef struct td_walk_options {
    bool follow_links; /* follow symbolic links found inside folders       */
} td_walk_options;

/* What the search passed over without an entry, for the caller to tell. */
typedef struct td_walk_counts {
    size_t links_not_followed; /* symbolic links inside folders, not followed */
    size_t repeats;            /* files and folders reached a second time     */
} td_walk_counts;

typedef struct td_walk td_walk;

/* An empty list.  NULL only when out of memory (err set). */
td_walk *td_walk_alloc(const td_walk_options *opt, td_error *err);

/* Add path and, for a folder, everything under it.  Problems with the
 * file system become entries (failed or skipped); the call itself fails
 * only when out of memory (TD_ENOMEM, the list keeps what it had). */
td_status td_walk_add(td_walk *w, const char *path, td_error *err);

/* The entries in the order found; owned by w. */
const td_walk_entry *td_walk_entries(const td_walk *w, size_t *n);

td_walk_counts td_walk_get_counts(const td_walk *w);

/* True for the names a folder search takes: .wav .flac .rf64 .w64 .csv .aif
 * .aiff .caf .mat, any case. */
bool td_walk_is_recording_name(const char *name);

void td_walk_free(td_walk *w);

#ifdef __cplusplus
}
#endif
#endif
