#include "rpc/tls.h"

#include <arpa/inet.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <grpcpp/security/tls_certificate_provider.h>
#include <grpcpp/security/tls_credentials_options.h>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "common/util/files.h"

namespace motionsearch::rpc {
namespace {

constexpr int64_t kMaxPemBytes = 1 << 20;

// A readable PEM file of the kind `what` ("certificate", "private key").
absl::Status CheckPemFile(const std::string& flag, const std::string& path, absl::string_view what) {
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxPemBytes);
  if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", text.status().message()));
  if (!absl::StrContains(*text, "-----BEGIN")) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", path, " is not a PEM ", what,
                                                   " (no '-----BEGIN' line)"));
  }
  return absl::OkStatus();
}

// OpenSSL objects freed on scope exit.
struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
using Bio = std::unique_ptr<BIO, BioFree>;
using Cert = std::unique_ptr<X509, X509Free>;
using Key = std::unique_ptr<EVP_PKEY, KeyFree>;

Bio MemoryBio(const std::string& text) { return Bio(BIO_new_mem_buf(text.data(), static_cast<int>(text.size()))); }

// The certificates of a PEM file, in order; InvalidArgument naming `flag` if none parses.
absl::StatusOr<std::vector<Cert>> ReadCertificates(const std::string& flag, const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxPemBytes);
  if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", text.status().message()));
  Bio bio = MemoryBio(*text);
  std::vector<Cert> certs;
  while (X509* x = PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr)) certs.emplace_back(x);
  ERR_clear_error();  // the end of the file reads as an error
  if (certs.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", path, " holds no PEM certificate"));
  }
  return certs;
}

// A certificate in force now: InvalidArgument if it has expired or is not valid yet.
absl::Status CheckValidNow(const std::string& flag, const std::string& path, X509* cert) {
  if (X509_cmp_current_time(X509_get0_notAfter(cert)) <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": the certificate in ", path, " has expired"));
  }
  if (X509_cmp_current_time(X509_get0_notBefore(cert)) > 0) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": the certificate in ", path, " is not valid yet"));
  }
  return absl::OkStatus();
}

// A certificate chain and the private key of its first certificate, in force now.
absl::Status CheckKeyPair(const std::string& cert_flag, const std::string& cert_path, const std::string& key_flag,
                          const std::string& key_path) {
  absl::StatusOr<std::vector<Cert>> chain = ReadCertificates(cert_flag, cert_path);
  if (!chain.ok()) return chain.status();
  if (absl::Status st = CheckValidNow(cert_flag, cert_path, (*chain)[0].get()); !st.ok()) return st;
  absl::StatusOr<std::string> text = ReadFileToString(key_path, kMaxPemBytes);
  if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat("--", key_flag, ": ", text.status().message()));
  Bio bio = MemoryBio(*text);
  Key key(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
  ERR_clear_error();
  if (key == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", key_flag, ": ", key_path, " holds no unencrypted PEM private key"));
  }
  if (X509_check_private_key((*chain)[0].get(), key.get()) != 1) {
    ERR_clear_error();
    return absl::InvalidArgumentError(absl::StrCat("--", key_flag, ": the key in ", key_path,
                                                   " does not belong to the certificate in --", cert_flag, " ",
                                                   cert_path));
  }
  return absl::OkStatus();
}

std::string Flag(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : absl::StrCat(prefix, "-", name);
}

std::shared_ptr<grpc::experimental::FileWatcherCertificateProvider> WatchFiles(const std::string& key,
                                                                              const std::string& cert,
                                                                              const std::string& ca, int interval_s) {
  return std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(key, cert, ca, interval_s);
}

}  // namespace

bool IsLoopbackHost(absl::string_view host) {
  if (host == "localhost") return true;
  absl::string_view bare = host;
  if (absl::ConsumePrefix(&bare, "[")) {
    if (!absl::ConsumeSuffix(&bare, "]")) return false;
  }
  const std::string text(bare);
  in_addr v4{};
  if (inet_pton(AF_INET, text.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, text.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;
}

std::string HostOf(absl::string_view address) {
  const size_t colon = address.rfind(':');
  if (colon == absl::string_view::npos || address.back() == ']') return std::string(address);
  return std::string(address.substr(0, colon));
}

std::vector<flags::FlagSpec> ServerSecurityFlags() {
  return {
      {"tls-cert", "FILE", "the server's certificate chain (PEM); with --tls-key, serves TLS (docs/security.md)"},
      {"tls-key", "FILE", "the server's private key (PEM)"},
      {"tls-client-ca", "FILE", "require client certificates signed by this CA (mutual TLS)"},
      {"allowed-client-identity", "NAME",
       "with --tls-client-ca: only a client certificate naming NAME (SAN or CN) may call; repeatable"},
      {"auth-token-file", "FILE", "require a bearer token from FILE ('TOKEN [admin]' per line; reread on change)"},
      {"tls-reload-s", "N", absl::StrCat("how often the certificate files are reread, s (default ",
                                         kDefaultTlsReloadSeconds, ")")},
      {"insecure", "", "plaintext, no TLS: only on a loopback --listen address (a warning is printed)"},
      {"reflection", "", "serve gRPC server reflection (off by default)"},
  };
}

absl::StatusOr<ServerSecurity> ServerSecurityFromArgs(const flags::Args& args, absl::string_view listen_host) {
  ServerSecurity s;
  s.insecure = args.Has("insecure");  // never by default
  s.reflection = args.Has("reflection");
  if (std::optional<std::string> v = args.Get("tls-cert")) s.cert_file = *v;
  if (std::optional<std::string> v = args.Get("tls-key")) s.key_file = *v;
  if (std::optional<std::string> v = args.Get("tls-client-ca")) s.client_ca_file = *v;
  if (std::optional<std::string> v = args.Get("auth-token-file")) s.auth_token_file = *v;
  s.allowed_client_identities = args.GetAll("allowed-client-identity");
  if (std::optional<std::string> v = args.Get("tls-reload-s");
      v && (!absl::SimpleAtoi(*v, &s.reload_interval_s) || s.reload_interval_s < 1 || s.reload_interval_s > 86400)) {
    return absl::InvalidArgumentError("--tls-reload-s takes seconds from 1 to 86400");
  }

  const bool tls = !s.cert_file.empty() || !s.key_file.empty();
  if (s.insecure && (tls || !s.client_ca_file.empty())) {
    return absl::InvalidArgumentError("--insecure cannot go with --tls-cert, --tls-key or --tls-client-ca");
  }
  if (s.insecure) {
    if (!IsLoopbackHost(listen_host)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--insecure is allowed only on a loopback address (127.0.0.1, ::1, localhost), not '", listen_host,
          "': anyone on the network could read and call the server. Give --tls-cert and --tls-key (docs/security.md)"));
    }
    if (!s.auth_token_file.empty()) {
      return absl::InvalidArgumentError(
          "--auth-token-file needs TLS (--tls-cert, --tls-key): a bearer token sent in plaintext can be read on the way");
    }
    if (!s.allowed_client_identities.empty()) {
      return absl::InvalidArgumentError("--allowed-client-identity needs --tls-client-ca (mutual TLS)");
    }
    return s;
  }
  if (!tls) {
    return absl::InvalidArgumentError(
        "no transport security chosen: give --tls-cert FILE and --tls-key FILE (docs/security.md), or --insecure "
        "on a loopback --listen address");
  }
  if (s.cert_file.empty() || s.key_file.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together: give both");
  }
  if (!s.allowed_client_identities.empty() && s.client_ca_file.empty()) {
    return absl::InvalidArgumentError("--allowed-client-identity needs --tls-client-ca (mutual TLS)");
  }
  for (const std::string& name : s.allowed_client_identities) {
    if (name.empty()) return absl::InvalidArgumentError("--allowed-client-identity: the name is empty");
  }
  if (absl::Status st = CheckPemFile("tls-cert", s.cert_file, "certificate"); !st.ok()) return st;
  if (absl::Status st = CheckPemFile("tls-key", s.key_file, "private key"); !st.ok()) return st;
  if (absl::Status st = CheckKeyPair("tls-cert", s.cert_file, "tls-key", s.key_file); !st.ok()) return st;
  if (!s.client_ca_file.empty()) {
    if (absl::Status st = CheckPemFile("tls-client-ca", s.client_ca_file, "certificate"); !st.ok()) return st;
    if (absl::StatusOr<std::vector<Cert>> ca = ReadCertificates("tls-client-ca", s.client_ca_file); !ca.ok()) {
      return ca.status();
    }
  }
  return s;
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const ServerSecurity& security) {
  if (security.insecure) return grpc::InsecureServerCredentials();
  if (security.cert_file.empty() || security.key_file.empty()) {
    return absl::InvalidArgumentError("TLS needs a certificate and a key file");
  }
  const bool mutual = !security.client_ca_file.empty();
  grpc::experimental::TlsServerCredentialsOptions options(
      WatchFiles(security.key_file, security.cert_file, security.client_ca_file, security.reload_interval_s));
  options.watch_identity_key_cert_pairs();
  if (mutual) options.watch_root_certs();
  options.set_cert_request_type(mutual ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                                       : GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::experimental::TlsServerCredentials(options);
  if (credentials == nullptr) return absl::InternalError("gRPC refused the TLS server options");
  return credentials;
}

std::vector<flags::FlagSpec> ClientSecurityFlags(const std::string& prefix, const std::string& whom) {
  return {
      {Flag(prefix, "tls-ca"), "FILE", absl::StrCat("the CA that signed ", whom, "'s certificate (default: the system's)")},
      {Flag(prefix, "tls-cert"), "FILE", absl::StrCat("a client certificate to present to ", whom, " (mutual TLS)")},
      {Flag(prefix, "tls-key"), "FILE", absl::StrCat("the key of ", "--", Flag(prefix, "tls-cert"))},
      {Flag(prefix, "insecure"), "", absl::StrCat("plaintext to ", whom, ": only to loopback addresses")},
  };
}

absl::StatusOr<ClientSecurity> ClientSecurityFromArgs(const flags::Args& args, const std::string& prefix,
                                                      bool require_choice) {
  ClientSecurity s;
  const std::string ca = Flag(prefix, "tls-ca"), cert = Flag(prefix, "tls-cert"), key = Flag(prefix, "tls-key"),
                    insecure = Flag(prefix, "insecure");
  s.insecure = args.Has(insecure);
  if (std::optional<std::string> v = args.Get(ca)) s.ca_file = *v;
  if (std::optional<std::string> v = args.Get(cert)) s.cert_file = *v;
  if (std::optional<std::string> v = args.Get(key)) s.key_file = *v;
  const bool tls = !s.ca_file.empty() || !s.cert_file.empty() || !s.key_file.empty();
  if (s.insecure && tls) {
    return absl::InvalidArgumentError(absl::StrCat("--", insecure, " cannot go with --", ca, ", --", cert, " or --", key));
  }
  if (!s.insecure && !tls && require_choice) {
    return absl::InvalidArgumentError(absl::StrCat("give --", ca, " FILE (and --", cert, ", --", key,
                                                   " for mutual TLS), or --", insecure,
                                                   " for servers on loopback (docs/security.md)"));
  }
  if (s.cert_file.empty() != s.key_file.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("--", cert, " and --", key, " go together: give both"));
  }
  if (!s.ca_file.empty()) {
    if (absl::Status st = CheckPemFile(ca, s.ca_file, "certificate"); !st.ok()) return st;
    if (absl::StatusOr<std::vector<Cert>> certs = ReadCertificates(ca, s.ca_file); !certs.ok()) return certs.status();
  }
  if (!s.cert_file.empty()) {
    if (absl::Status st = CheckPemFile(cert, s.cert_file, "certificate"); !st.ok()) return st;
    if (absl::Status st = CheckPemFile(key, s.key_file, "private key"); !st.ok()) return st;
    if (absl::Status st = CheckKeyPair(cert, s.cert_file, key, s.key_file); !st.ok()) return st;
  }
  return s;
}

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const ClientSecurity& security, const std::vector<std::string>& addresses) {
  if (security.insecure) {
    std::vector<std::string> remote;
    for (const std::string& a : addresses) {
      if (!IsLoopbackHost(HostOf(a))) remote.push_back(a);
    }
    if (!remote.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("plaintext (insecure) is allowed only to loopback addresses, not to ",
                                                     absl::StrJoin(remote, ", "), " (docs/security.md)"));
    }
    return grpc::InsecureChannelCredentials();
  }
  grpc::experimental::TlsChannelCredentialsOptions options;
  const bool identity = !security.cert_file.empty();
  if (identity || !security.ca_file.empty()) {
    // Without a CA file the provider has no roots, and gRPC uses the system's.
    options.set_certificate_provider(
        WatchFiles(security.key_file, security.cert_file, security.ca_file, security.reload_interval_s));
    if (!security.ca_file.empty()) options.watch_root_certs();
    if (identity) options.watch_identity_key_cert_pairs();
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::experimental::TlsCredentials(options);
  if (credentials == nullptr) return absl::InternalError("gRPC refused the TLS channel options");
  return credentials;
}

}  // namespace motionsearch::rpc
