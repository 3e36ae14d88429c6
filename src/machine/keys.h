/*
 * Internal to src/machine: the size the loader reserves for the key table
 * (keys.c checks its table against it at compile time).
 */
#ifndef TD_MACHINE_KEYS_H
#define TD_MACHINE_KEYS_H

#define TD_MACHINE_KEYS_MAX 256

#endif
