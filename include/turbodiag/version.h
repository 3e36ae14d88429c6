/*
 * The version of turbodiag, shown in the reports' headers so that a report
 * read months later says which tool wrote it.  Raised by hand at a release.
 */
#ifndef TURBODIAG_VERSION_H
#define TURBODIAG_VERSION_H

#define TD_VERSION "0.1.0"

#endif
