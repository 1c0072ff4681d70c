# Copies idl/kwsim.idl for fastddsgen with the enumerator CLOCK_REALTIME
# renamed CLOCK_MODE_REALTIME: fastddsgen emits it unprefixed in C++, where
# <time.h>'s CLOCK_REALTIME macro breaks the enum. Enumerator names never go
# on the wire (CDR carries the ordinal), so the types stay identical.
file(READ ${IN} idl)
string(REGEX REPLACE "([^A-Za-z0-9_])CLOCK_REALTIME([^A-Za-z0-9_])" "\\1CLOCK_MODE_REALTIME\\2" idl "${idl}")
get_filename_component(dir ${OUT} DIRECTORY)
file(MAKE_DIRECTORY ${dir})
file(WRITE ${OUT} "${idl}")
