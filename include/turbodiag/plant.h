/*
 * A plant's folders of recordings and what each holds (diagnose watch
 * --config FILE): an INI file with one [folder NAME] section per folder,
 * read with the machine description's reader (src/machine/rawini.c, the
 * one user of inih), so that its messages name FILE:LINE alike.
 *
 *   [folder pump1]
 *   path = /srv/vibration/pump1        ; required: the folder watched
 *   machine-name = pump-1              ; stored with each recording
 *   sensor = DE                        ; stored with each recording
 *   machine = /etc/turbodiag/pump1.ini ; a machine description (analyze --machine)
 *   baseline = /srv/vibration/base/pump1  ; a baseline file or folder (scan --baseline)
 *
 * Relative paths are taken from the folder the configuration file is in.
 * Keys not listed are refused with their line, and so are two sections of
 * the same folder path.  Nothing is checked on disk here: the caller
 * decides what a missing folder means.
 *
 * Ownership: td_plant_read() allocates the td_plant, freed by
 * td_plant_free() (NULL-safe); every string belongs to it.
 */
#ifndef TURBODIAG_PLANT_H
#define TURBODIAG_PLANT_H

#include <stddef.h>
#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct td_plant_folder {
    char *name;                  /* the section's NAME                       */
    char *path;                  /* the folder (required)                    */
    char *machine_name;          /* NULL when not given                      */
    char *sensor;                /* NULL when not given                      */
    char *machine;               /* machine description file, or NULL        */
    char *baseline;              /* baseline file or folder, or NULL         */
    int line;                    /* line of the section header               */
} td_plant_folder;

typedef struct td_plant {
    size_t n;
    td_plant_folder *folders;    /* in the order of the file                 */
} td_plant;

/* Read path.  TD_EIO when it cannot be read, TD_EFORMAT naming FILE:LINE
 * for a bad line, a section other than [folder NAME], an unknown key, a
 * folder without a path, and a folder path given twice; TD_EINVAL for a
 * file without any folder. */
td_status td_plant_read(const char *path, td_plant **out, td_error *err);
void td_plant_free(td_plant *p);

#ifdef __cplusplus
}
#endif
#endif
