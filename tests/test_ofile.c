/* Output files by the kind of their target (issue 11): regular files are
 * replaced atomically with their mode kept, links are followed, devices and
 * FIFOs are written in place and stay what they are, a full device fails
 * with its reason, and an output that is an input is refused. */
#define _GNU_SOURCE
#include "tdtest.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include "turbodiag/ofile.h"

#define at td_test_scratch_path

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

static td_status put(const char *path, const char *text, td_error *err)
{
    td_ofile *of = td_ofile_open(path, err);
    if (of == NULL)
        return err->code;
    fputs(text, td_ofile_stream(of));
    return td_ofile_commit(of, err);
}

/* A replaced file keeps its permission bits (0600 stays 0600, 0640 stays
 * 0640); a new one gets 0666 less the umask. */
static void replaced_file_keeps_its_mode(void **state)
{
    (void)state;
    static const mode_t modes[] = {0600, 0640, 0604};
    td_error err;
    for (size_t i = 0; i < sizeof modes / sizeof modes[0]; i++) {
        const char *p = at("kept.json");
        write_text(p, "old\n");
        assert_int_equal(chmod(p, modes[i]), 0);
        assert_int_equal(put(p, "new\n", &err), TD_OK);
        struct stat st;
        assert_int_equal(stat(p, &st), 0);
        assert_int_equal(st.st_mode & 07777, modes[i]);
        char *text = td_test_slurp(p, NULL);
        assert_string_equal(text, "new\n");
        free(text);
        unlink(p);
    }
    mode_t mask = umask(022);
    const char *p = at("fresh.json");
    assert_int_equal(put(p, "x", &err), TD_OK);
    struct stat st;
    assert_int_equal(stat(p, &st), 0);
    assert_int_equal(st.st_mode & 07777, 0644);
    umask(mask);
    unlink(p);
}

/* A file without any write bit is not replaced, even by root (whose
 * access() check passes): its owner marked it so. */
static void read_only_file_is_refused(void **state)
{
    (void)state;
    const char *p = at("ro.json");
    write_text(p, "keep me\n");
    assert_int_equal(chmod(p, 0444), 0);
    td_error err;
    assert_int_equal(put(p, "lost\n", &err), TD_EIO);
    assert_non_null(strstr(err.msg, "read-only"));
    assert_non_null(strstr(err.msg, p));
    char *text = td_test_slurp(p, NULL);
    assert_string_equal(text, "keep me\n");
    free(text);
    assert_int_equal(td_test_count_files(td_test_scratch_dir()), 1);
    chmod(p, 0644);
    unlink(p);
}

/* A symbolic link stays a link and its target gets the new contents, also
 * through a chain of links and to a target that does not exist yet. */
static void symlink_target_is_replaced(void **state)
{
    (void)state;
    td_error err;
    char target[4300];
    snprintf(target, sizeof target, "%s", at("target.json"));
    write_text(target, "old\n");
    assert_int_equal(chmod(target, 0600), 0);
    assert_int_equal(symlink("target.json", at("link1")), 0);
    assert_int_equal(symlink("link1", at("link2")), 0);
    assert_int_equal(put(at("link2"), "new\n", &err), TD_OK);
    struct stat st;
    assert_int_equal(lstat(at("link1"), &st), 0);
    assert_true(S_ISLNK(st.st_mode));
    assert_int_equal(lstat(at("link2"), &st), 0);
    assert_true(S_ISLNK(st.st_mode));
    assert_int_equal(lstat(target, &st), 0);
    assert_true(S_ISREG(st.st_mode));
    assert_int_equal(st.st_mode & 07777, 0600);
    char *text = td_test_slurp(target, NULL);
    assert_string_equal(text, "new\n");
    free(text);

    /* A dangling link: its target is created. */
    assert_int_equal(symlink("made.json", at("dangling")), 0);
    assert_int_equal(put(at("dangling"), "made\n", &err), TD_OK);
    assert_int_equal(lstat(at("dangling"), &st), 0);
    assert_true(S_ISLNK(st.st_mode));
    text = td_test_slurp(at("made.json"), NULL);
    assert_non_null(text);
    assert_string_equal(text, "made\n");
    free(text);

    /* A loop of links is an error, not a hang. */
    assert_int_equal(symlink("loopb", at("loopa")), 0);
    assert_int_equal(symlink("loopa", at("loopb")), 0);
    assert_int_equal(put(at("loopa"), "x", &err), TD_EIO);
    assert_non_null(strstr(err.msg, strerror(ELOOP)));
}

/* A character device is written in place: as root the test makes its own
 * null device node (major 1, minor 3) in its folder, and it must still be
 * that device afterwards, not a regular file renamed over it. */
static void device_node_stays_a_device(void **state)
{
    (void)state;
    if (geteuid() != 0)
        skip(); /* the FIFO test below covers in-place writing otherwise */
    const char *node = at("null");
    assert_int_equal(mknod(node, S_IFCHR | 0666, makedev(1, 3)), 0);
    td_error err;
    assert_int_equal(put(node, "{\"into\": \"the device\"}\n", &err), TD_OK);
    struct stat st;
    assert_int_equal(lstat(node, &st), 0);
    assert_true(S_ISCHR(st.st_mode));
    assert_int_equal(major(st.st_rdev), 1);
    assert_int_equal(minor(st.st_rdev), 3);
    assert_int_equal(td_test_count_files(td_test_scratch_dir()), 1); /* no temporary beside it */
    unlink(node);
}

/* A FIFO is written in place: a reader on the other end receives every
 * byte and the FIFO stays a FIFO. */
static void fifo_is_written_in_place(void **state)
{
    (void)state;
    const char *fifo = at("pipe.json");
    const char *got = at("received");
    assert_int_equal(mkfifo(fifo, 0600), 0);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        char cmd[9000];
        snprintf(cmd, sizeof cmd, "cat '%s' > '%s'", fifo, got);
        _exit(system(cmd) == 0 ? 0 : 1);
    }
    td_error err;
    assert_int_equal(put(fifo, "through the pipe\n", &err), TD_OK);
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    char *text = td_test_slurp(got, NULL);
    assert_string_equal(text, "through the pipe\n");
    free(text);
    struct stat st;
    assert_int_equal(lstat(fifo, &st), 0);
    assert_true(S_ISFIFO(st.st_mode));
    unlink(fifo);
    unlink(got);
}

/* /dev/full takes no byte: the commit fails with the reason, and enough
 * output to pass through stdio's buffer mid-stream fails the same way. */
static void full_device_reports_no_space(void **state)
{
    (void)state;
    struct stat st;
    if (stat("/dev/full", &st) != 0 || !S_ISCHR(st.st_mode))
        skip();
    td_error err;
    assert_int_equal(put("/dev/full", "{}\n", &err), TD_EIO);
    assert_non_null(strstr(err.msg, "/dev/full"));
    assert_non_null(strstr(err.msg, "No space left on device"));

    td_ofile *of = td_ofile_open("/dev/full", &err);
    assert_non_null(of);
    assert_true(td_ofile_in_place(of));
    assert_null(td_ofile_tmp_path(of));
    for (int i = 0; i < 100000; i++)
        fputs("0123456789", td_ofile_stream(of));
    assert_int_equal(td_ofile_commit(of, &err), TD_EIO);
    assert_non_null(strstr(err.msg, "No space left on device"));
    assert_int_equal(stat("/dev/full", &st), 0);
    assert_true(S_ISCHR(st.st_mode));
}

/* "-" is standard output, written in place. */
static void dash_is_standard_output(void **state)
{
    (void)state;
    const char *p = at("stdout.txt");
    fflush(stdout);
    int saved = dup(STDOUT_FILENO);
    int fd = open(p, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    assert_true(saved >= 0 && fd >= 0);
    dup2(fd, STDOUT_FILENO);
    close(fd);
    td_error err;
    td_status st = put("-", "on stdout\n", &err);
    fflush(stdout);
    dup2(saved, STDOUT_FILENO);
    close(saved);
    assert_int_equal(st, TD_OK);
    char *text = td_test_slurp(p, NULL);
    assert_string_equal(text, "on stdout\n");
    free(text);
    unlink(p);
}

/* Directories, sockets and empty names are refused with a reason. */
static void other_kinds_are_refused(void **state)
{
    (void)state;
    td_error err;
    assert_int_equal(mkdir(at("sub"), 0700), 0);
    assert_int_equal(put(at("sub"), "x", &err), TD_EIO);
    assert_non_null(strstr(err.msg, "is a directory"));
    rmdir(at("sub"));

    int s = socket(AF_UNIX, SOCK_STREAM, 0);
    assert_true(s >= 0);
    struct sockaddr_un sa;
    memset(&sa, 0, sizeof sa);
    sa.sun_family = AF_UNIX;
    const char *sp = at("sock");
    if (strlen(sp) < sizeof sa.sun_path) {
        memcpy(sa.sun_path, sp, strlen(sp) + 1);
        assert_int_equal(bind(s, (struct sockaddr *)&sa, sizeof sa), 0);
        assert_int_equal(put(sp, "x", &err), TD_EIO);
        assert_non_null(strstr(err.msg, "is a socket"));
        unlink(sp);
    }
    close(s);
    assert_int_equal(put("", "x", &err), TD_EINVAL);
    assert_int_equal(td_test_count_files(td_test_scratch_dir()), 0);
}

/* A write error in the middle of a regular file (here: a file-size limit,
 * EFBIG) fails the commit with its reason and leaves the old file. */
static void failed_write_keeps_the_old_file(void **state)
{
    (void)state;
    const char *p = at("big.json");
    write_text(p, "old\n");
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        /* The child cannot write past 1000 bytes; SIGXFSZ ignored makes
         * write(2) return EFBIG instead of killing it. */
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit lim = {1000, 1000};
        if (setrlimit(RLIMIT_FSIZE, &lim) != 0)
            _exit(3);
        td_error err;
        td_ofile *of = td_ofile_open(p, &err);
        if (of == NULL)
            _exit(4);
        for (int i = 0; i < 10000; i++)
            fputs("0123456789", td_ofile_stream(of));
        if (td_ofile_commit(of, &err) != TD_EIO)
            _exit(5);
        _exit(strstr(err.msg, strerror(EFBIG)) != NULL ? 0 : 6);
    }
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
    assert_int_equal(td_test_count_files(td_test_scratch_dir()), 1); /* no temporary left */
    char *text = td_test_slurp(p, NULL);
    assert_string_equal(text, "old\n");
    free(text);
    unlink(p);
}

/* The same file as an input, by name, symlink or hard link, is refused;
 * two outputs on one new name too; distinct files and devices pass. */
static void outputs_that_are_inputs_are_refused(void **state)
{
    (void)state;
    const char *rec = at("rec.wav");
    write_text(rec, "RIFF");
    assert_int_equal(symlink("rec.wav", at("sym.wav")), 0);
    assert_int_equal(link(rec, at("hard.wav")), 0);
    td_error err;
    const td_ofile_role in[] = {{rec, "recording"}, {NULL, "--baseline"}};
    const char *same[] = {rec, at("sym.wav"), at("hard.wav")};
    for (size_t i = 0; i < 3; i++) {
        td_ofile_role out[] = {{"-", "--text"}, {same[i], "--json"}};
        assert_int_equal(td_ofile_check_roles(out, 2, in, 2, &err), TD_EINVAL);
        assert_non_null(strstr(err.msg, same[i]));
        assert_non_null(strstr(err.msg, "--json"));
        assert_non_null(strstr(err.msg, "recording"));
    }
    const td_ofile_role fine[] = {{at("new.json"), "--json"}, {"/dev/stdout", "--report"}};
    assert_int_equal(td_ofile_check_roles(fine, 2, in, 2, &err), TD_OK);
    const td_ofile_role twice[] = {{at("out.json"), "--json"}, {at("./out.json"), "--report"}};
    assert_int_equal(td_ofile_check_roles(twice, 2, in, 2, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "same file"));
    /* Character devices never clash: the same device (here /dev/zero) read and written. */
    const td_ofile_role dev_in[] = {{"/dev/zero", "recording"}};
    const td_ofile_role dev_out[] = {{"/dev/zero", "--json"}};
    assert_int_equal(td_ofile_check_roles(dev_out, 1, dev_in, 1, &err), TD_OK);
    char *text = td_test_slurp(rec, NULL);
    assert_string_equal(text, "RIFF");
    free(text);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test_setup_teardown(replaced_file_keeps_its_mode, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(read_only_file_is_refused, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(symlink_target_is_replaced, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(device_node_stays_a_device, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(fifo_is_written_in_place, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(full_device_reports_no_space, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(dash_is_standard_output, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(other_kinds_are_refused, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(failed_write_keeps_the_old_file, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(outputs_that_are_inputs_are_refused, td_test_scratch_setup, td_test_scratch_teardown),
};

TD_TEST_MAIN("ofile", tests)
