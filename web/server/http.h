// Debian's cpp-httplib (libcpp-httplib-dev), included the one way this
// project may: glibc's <resolv.h>, which httplib.h includes, defines `_res`
// as a macro, and Eigen names parameters `_res`; undefined here, after
// httplib, so that headers with Eigen may follow. Nothing of ours uses the
// resolver's state.
#ifndef MOTIONSEARCH_WEB_SERVER_HTTP_H_
#define MOTIONSEARCH_WEB_SERVER_HTTP_H_

#include <httplib.h>

#ifdef _res
#undef _res
#endif

#endif  // MOTIONSEARCH_WEB_SERVER_HTTP_H_
