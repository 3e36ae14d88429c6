/* simulate sweep (simulate/cmd_sweep.c): argv[0] is "sweep". */
#ifndef TD_SIMULATE_CMD_SWEEP_H
#define TD_SIMULATE_CMD_SWEEP_H
int simulate_cmd_sweep(int argc, char **argv);
#endif
