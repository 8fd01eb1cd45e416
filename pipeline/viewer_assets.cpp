// The viewer's page shell and bundled script, linked into the binary (see view.h). The
// paths come from CMake; both files end up as read-only byte arrays.
#include <string>

#ifdef WAYMARK_VIEWER_JS
#define WAYMARK_INCBIN(name, file)    \
  __asm__(                            \
      ".section .rodata\n"            \
      ".global " #name                \
      "\n"                            \
      ".type " #name                  \
      ", @object\n"                   \
      ".balign 16\n" #name            \
      ":\n"                           \
      ".incbin \"" file               \
      "\"\n"                          \
      ".global " #name "_end\n" #name \
      "_end:\n"                       \
      ".byte 0\n"                     \
      ".previous\n");                 \
  extern "C" const char name[];       \
  extern "C" const char name##_end[];

WAYMARK_INCBIN(waymark_viewer_js, WAYMARK_VIEWER_JS)
WAYMARK_INCBIN(waymark_viewer_html, WAYMARK_VIEWER_HTML)
#endif

namespace waymark {

bool viewer_assets(std::string* html, std::string* script) {
#ifdef WAYMARK_VIEWER_JS
  *html = std::string(waymark_viewer_html, waymark_viewer_html_end);
  *script = std::string(waymark_viewer_js, waymark_viewer_js_end);
  return true;
#else
  (void)html;
  (void)script;
  return false;
#endif
}

}  // namespace waymark
