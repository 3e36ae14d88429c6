#!/bin/sh
# The naming rule of the public API (docs/architecture.md): every function
# a public header include/turbodiag/X.h declares is named td_X_... (or
# td_X), so that a reader finds a function's module, header and folder
# from its name, as in GSL.  units.h and version.h are header-only
# constants and conversions of the core and are exempt.
#
#   sh tools/check_names.sh [ROOT]
#
# Prints "header:line: function NAME is not named td_X_..." for each
# offence.  Exit status: 0 when every name follows the rule, 1 otherwise,
# 2 when ROOT has no public headers.
set -u
root=${1:-$(cd "$(dirname "$0")/.." && pwd)}
set -- "$root"/include/turbodiag/*.h
[ -f "$1" ] || { echo "check_names: no headers under $root/include/turbodiag" >&2; exit 2; }
exec perl -e '
my $bad = 0;
for my $h (@ARGV) {
    my ($m) = $h =~ m{([^/]+)\.h$};
    next if $m eq "units" || $m eq "version";
    open my $fh, "<", $h or die "check_names: $h: $!\n";
    local $/; my $s = <$fh>; close $fh;
    # Blank out comments, preprocessor lines and braces bodies (inline
    # functions, structs, enums) but keep the newlines, so that line
    # numbers stay right.
    my $blank = sub { (my $t = $_[0]) =~ s/[^\n]/ /g; $t };
    $s =~ s{/\*.*?\*/}{$blank->($&)}gse;
    $s =~ s{^[ \t]*#\s*ifdef\s+__cplusplus\b.*?^[ \t]*#\s*endif[^\n]*}{$blank->($&)}gmse;
    $s =~ s{//[^\n]*}{$blank->($&)}ge;
    $s =~ s{^[ \t]*#(?:[^\n]*\\\n)*[^\n]*}{$blank->($&)}gme;
    1 while $s =~ s{\{[^{}]*\}}{$blank->($&)}gse;
    while ($s =~ m{([^;]*);}g) {
        my ($stmt, $end) = ($1, pos($s));
        next if $stmt =~ /\btypedef\b/;
        next unless $stmt =~ /\b(td_\w+)\s*\(/;
        my $name = $1;
        next if $name eq "td_$m" || index($name, "td_${m}_") == 0;
        my $at = $end - length($stmt) - 1 + $-[1];
        my $line = 1 + (substr($s, 0, $at) =~ tr/\n//);
        my $rel = $h; $rel =~ s{.*/(include/)}{$1};
        print "$rel:$line: function $name is not named td_${m}_...\n";
        $bad = 1;
    }
}
exit $bad;
' "$@"
