/*
 * An output folder whose files commit together (simulate -o DIR).
 *
 * A run writes many files (one WAV per sensor, CSV tables, summary.json);
 * committing them one rename at a time would leave a mix of old and new
 * files, or temporaries, after a full disk or a kill -9 between two
 * renames.  Instead the whole folder is the unit:
 *
 *   td_rundir_open()    checks DIR and makes a fresh folder beside it,
 *                       "<DIR>.tmp.XXXXXX" (same parent, so that the final
 *                       switch is one rename on one file system);
 *   ...                 the run writes every output into td_rundir_path();
 *   td_rundir_commit()  lists the files in "manifest.txt", fsyncs, and puts
 *                       the folder in place with one renameat2(2):
 *                       RENAME_NOREPLACE when DIR does not exist,
 *                       RENAME_EXCHANGE when it does (the previous run then
 *                       sits at the temporary name and is removed, file by
 *                       file as its manifest lists them);
 *   td_rundir_abort()   removes the temporary folder and what the run wrote.
 *
 * At every moment DIR is the previous run or the new one, never a mix.
 *
 * Only what simulate wrote is ever replaced or removed: an existing DIR is
 * accepted when it is empty or when every entry in it is listed in its
 * manifest.txt (a previous run).  Anything else in it, and any input of
 * the run found in it (same device and inode, so a hard link counts), is
 * refused with TD_EINVAL before the run starts, naming the file; so is a
 * DIR that is not a folder (an input given as DIR, say).  A symbolic link
 * named as DIR is followed: the folder it points to is the one replaced.
 * The check is repeated just before the switch, for files that appeared
 * during the run; then the new run is kept under its temporary name (the
 * message gives it) rather than thrown away.
 *
 * A kill -9 cannot be cleaned up after: it leaves at most one
 * "<DIR>.tmp.XXXXXX" beside DIR (never anything inside it).  Each folder
 * is held with flock(2) while its run lives, so the next run into DIR
 * removes the ones whose owner has died, and only the files in them.
 *
 * Ownership: open allocates, commit and abort free (abort is NULL-safe).
 */
#ifndef TURBODIAG_RUNDIR_H
#define TURBODIAG_RUNDIR_H

#include <signal.h>
#include <stddef.h>

#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* File name of the list of a run's files inside its folder. */
#define TD_RUNDIR_MANIFEST "manifest.txt"

typedef struct td_rundir td_rundir;

/* Check dir (see above) against the run's inputs (ninputs paths, may be
 * 0) and create the temporary folder.  NULL on failure (err set). */
td_rundir *td_rundir_open(const char *dir, const char *const *inputs, size_t ninputs,
                          td_error *err);

/* The folder to write into, and the folder it becomes (owned by rd). */
const char *td_rundir_path(const td_rundir *rd);
const char *td_rundir_final(const td_rundir *rd);

/* Write the manifest and switch the folder into place.  cancel (may be
 * NULL) is read last before the switch: when set, nothing is switched and
 * TD_EINTERRUPT returned.  On any failure before the switch DIR is
 * untouched and the temporary folder removed (except when DIR gained
 * foreign files, see above).  Frees rd. */
td_status td_rundir_commit(td_rundir *rd, volatile sig_atomic_t *cancel, td_error *err);

/* Remove the temporary folder and its files.  Frees rd.  NULL-safe. */
void td_rundir_abort(td_rundir *rd);

/* Replace every occurrence of the temporary folder's path in err's message
 * by the final folder's, so that a message names the file the user asked
 * for (DIR/sensors.csv), not the temporary it was being written to. */
void td_rundir_rename_in_message(const td_rundir *rd, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
