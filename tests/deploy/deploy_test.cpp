// deploy/ checked offline (no Docker engine or cluster here): every config file the
// manifests carry is a valid sscregd config (unknown keys are errors), the Kubernetes
// objects parse and agree with it (ports, probes, mounts), compose points at real files,
// and the systemd unit passes systemd-analyze verify.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <yaml-cpp/yaml.h>

#include "server/options.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg {
namespace {

namespace fs = std::filesystem;
const std::string kDeploy = std::string(SSCREG_SOURCE_DIR) + "/deploy";

server::ServerOptions load(const std::string& path) {
  auto o = server::load_config(path);
  EXPECT_TRUE(o.ok()) << path << ": " << o.status().to_string();
  return o.ok() ? *o : server::ServerOptions{};
}

std::string port_of(const std::string& listen) { return listen.substr(listen.rfind(':') + 1); }

std::map<std::string, YAML::Node> k8s_objects() {
  std::map<std::string, YAML::Node> out;
  for (const auto& e : fs::directory_iterator(kDeploy + "/k8s")) {
    for (const auto& doc : YAML::LoadAllFromFile(e.path().string())) {
      EXPECT_TRUE(doc["apiVersion"] && doc["kind"] && doc["metadata"]["name"]) << e.path();
      out[doc["kind"].as<std::string>()] = doc;
    }
  }
  return out;
}

TEST(Deploy, TheExampleConfigListsValidKeysAndPassesValidation) {
  const auto o = load(kDeploy + "/sscregd.yaml");
  EXPECT_EQ(o.listen, "0.0.0.0:50051");
  EXPECT_FALSE(o.tokens_file.empty()) << "a non-loopback example must use tokens";
  EXPECT_TRUE(server::validate(o).ok()) << server::validate(o).to_string();
  // Every key of ServerOptions appears in the example (a new option must be documented).
  const YAML::Node root = YAML::LoadFile(kDeploy + "/sscregd.yaml");
  for (const char* key : {"listen", "data_dir", "store", "store_lease_s", "instance_id", "references", "reference_cache", "reference_memory_budget",
                          "reference_tile_size_m", "reference_tile_margin_m", "workers", "threads", "tokens_file",
                          "tls_cert", "tls_key", "metrics_listen", "dashboard_listen", "insecure", "max_message_bytes", "drain_timeout_s",
                          "limits"})
    EXPECT_TRUE(root[key]) << key << " is missing from deploy/sscregd.yaml";
}

TEST(Deploy, KubernetesObjectsParseAndAgreeWithTheirConfig) {
  auto objs = k8s_objects();
  for (const char* kind : {"Deployment", "Service", "ConfigMap", "Secret", "PersistentVolumeClaim", "PodDisruptionBudget",
                           "HorizontalPodAutoscaler"})
    ASSERT_TRUE(objs.count(kind)) << kind << " missing in deploy/k8s";
  // The ConfigMap's config is a valid sscregd config.
  test::TempDir tmp;
  const std::string cfg = tmp.path("sscregd.yaml");
  std::ofstream(cfg) << objs["ConfigMap"]["data"]["sscregd.yaml"].as<std::string>();
  const auto o = load(cfg);
  EXPECT_TRUE(server::validate(o).ok()) << server::validate(o).to_string();
  const YAML::Node spec = objs["Deployment"]["spec"]["template"]["spec"];
  const YAML::Node c = spec["containers"][0];
  std::map<std::string, std::string> ports;
  for (const auto& p : c["ports"]) ports[p["name"].as<std::string>()] = p["containerPort"].as<std::string>();
  EXPECT_EQ(ports["grpc"], port_of(o.listen));
  EXPECT_EQ(ports["metrics"], port_of(o.metrics_listen));
  EXPECT_EQ(ports["dashboard"], port_of(o.dashboard_listen));
  for (const char* probe : {"startupProbe", "readinessProbe", "livenessProbe"})
    EXPECT_EQ(c[probe]["grpc"]["port"].as<std::string>(), port_of(o.listen)) << probe << " must ask grpc.health.v1";
  // The config's paths live on the mounts: data, the secret (tokens, TLS), the config itself.
  std::set<std::string> mounts;
  for (const auto& m : c["volumeMounts"]) mounts.insert(m["mountPath"].as<std::string>());
  auto under_a_mount = [&](const std::string& path) {
    for (const auto& m : mounts)
      if (path.rfind(m + "/", 0) == 0 || path == m) return true;
    return false;
  };
  EXPECT_TRUE(under_a_mount(o.data_dir));
  EXPECT_TRUE(under_a_mount(o.tokens_file));
  EXPECT_TRUE(under_a_mount(o.tls_cert));
  for (const auto& r : o.references) EXPECT_TRUE(under_a_mount(r)) << r;
  const auto args = c["args"];
  EXPECT_EQ(args[0].as<std::string>(), "--config");
  EXPECT_TRUE(under_a_mount(args[1].as<std::string>()));
  // The secret holds what the config names.
  for (const char* key : {"tokens", "tls.crt", "tls.key"}) EXPECT_TRUE(objs["Secret"]["stringData"][key]) << key;
  EXPECT_EQ(objs["Service"]["spec"]["ports"][0]["port"].as<std::string>(), port_of(o.listen));
  // Several replicas on the shared queue and a shared volume.
  EXPECT_EQ(o.store.rfind("postgresql://", 0), 0u) << "replicas need the PostgreSQL queue";
  EXPECT_GE(objs["Deployment"]["spec"]["replicas"].as<int>(), 2);
  EXPECT_EQ(objs["PersistentVolumeClaim"]["spec"]["accessModes"][0].as<std::string>(), "ReadWriteMany");
  bool pg_password = false;
  for (const auto& e : c["env"])
    if (e["name"].as<std::string>() == "PGPASSWORD" &&
        objs["Secret"]["stringData"][e["valueFrom"]["secretKeyRef"]["key"].as<std::string>()])
      pg_password = true;
  EXPECT_TRUE(pg_password) << "PGPASSWORD from a key the Secret has";
  EXPECT_EQ(objs["HorizontalPodAutoscaler"]["spec"]["scaleTargetRef"]["name"].as<std::string>(),
            objs["Deployment"]["metadata"]["name"].as<std::string>());
  EXPECT_EQ(objs["PodDisruptionBudget"]["spec"]["minAvailable"].as<int>(), 1);
  EXPECT_TRUE(spec["securityContext"]["runAsNonRoot"].as<bool>());
}

TEST(Deploy, ComposeRunsTwoDaemonsOnPostgresAndTheirConfigIsValid) {
  const YAML::Node compose = YAML::LoadFile(kDeploy + "/compose.yaml");
  ASSERT_TRUE(compose["services"]["postgres"]);
  std::set<std::string> instances;
  for (const char* name : {"sscregd-1", "sscregd-2"}) {
    const YAML::Node s = compose["services"][name];
    ASSERT_TRUE(s) << name;
    instances.insert(s["command"][1].as<std::string>());
    EXPECT_TRUE(s["depends_on"]["postgres"]) << name;
  }
  EXPECT_EQ(instances.size(), 2u) << "each daemon needs its own instance id";
  const YAML::Node s = compose["services"]["sscregd-1"];
  EXPECT_TRUE(fs::exists(kDeploy + "/" + s["build"]["context"].as<std::string>() + "/" + s["build"]["dockerfile"].as<std::string>()));
  bool config = false;
  for (const auto& v : s["volumes"]) {
    const std::string m = v.as<std::string>();
    if (m.rfind("./", 0) != 0) continue;
    const std::string host = m.substr(2, m.find(':') - 2);
    if (host.find("sscregd.yaml") != std::string::npos) {
      config = true;
      const auto o = load(kDeploy + "/" + host);
      EXPECT_TRUE(server::validate(o).ok()) << server::validate(o).to_string();
      EXPECT_EQ(o.store.rfind("postgresql://", 0), 0u) << "the two daemons need the shared queue";
      EXPECT_NE(o.store.find("@postgres:"), std::string::npos) << "the compose service's host name";
    }
  }
  EXPECT_TRUE(config) << "compose must mount a config";
}

TEST(Deploy, DockerfileRunsAsNonRootWithAHealthCheck) {
  const std::string d = test::read_file(kDeploy + "/Dockerfile");
  EXPECT_NE(d.find("FROM debian:12 AS build"), std::string::npos);
  EXPECT_NE(d.find("FROM debian:12-slim"), std::string::npos);
  EXPECT_NE(d.find("USER sscreg"), std::string::npos);
  EXPECT_NE(d.find("HEALTHCHECK"), std::string::npos);
  EXPECT_NE(d.find("\"health\""), std::string::npos);
  EXPECT_EQ(d.find("-dev", d.find("FROM debian:12-slim")), std::string::npos) << "no -dev packages in the final image";
  EXPECT_TRUE(fs::exists(kDeploy + "/sscregd.yaml"));
}

TEST(Deploy, TheSystemdUnitPassesSystemdAnalyzeVerify) {
  if (std::system("command -v systemd-analyze >/dev/null 2>&1") != 0) GTEST_SKIP() << "systemd-analyze is not installed";
  test::TempDir tmp;
  std::string unit = test::read_file(kDeploy + "/systemd/sscregd.service");
  for (const char* key : {"NoNewPrivileges=yes", "ProtectSystem=strict", "DynamicUser=yes", "PrivateTmp=yes"})
    EXPECT_NE(unit.find(key), std::string::npos) << key;
  // verify insists that ExecStart exists: point it at the binary just built.
  const std::string from = "/usr/local/bin/sscregd";
  unit.replace(unit.find(from), from.size(), SSCREGD);
  const std::string path = tmp.path("sscregd.service");
  test::write_file(path, unit);
  const std::string cmd = "systemd-analyze verify " + path + " 2>" + tmp.path("err");
  EXPECT_EQ(std::system(cmd.c_str()), 0) << test::read_file(tmp.path("err"));
  const std::string err = test::read_file(tmp.path("err"));
  EXPECT_EQ(err.find("sscregd.service:"), std::string::npos) << "warnings about the unit: " << err;
}

}  // namespace
}  // namespace sscreg
