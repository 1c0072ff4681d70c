# Writes OUT: a C++ file defining kwsim::record::kIdlText as the text of IN.
file(READ ${IN} _text)
file(WRITE ${OUT} "// Generated from idl/kwsim.idl by embed_idl.cmake.\n#include <string_view>\nnamespace kwsim::record {\nextern const std::string_view kIdlText;\nconst std::string_view kIdlText = R\"kwsimidl(${_text})kwsimidl\";\n}  // namespace kwsim::record\n")
