# Only coordinator pods (the writer is one too) reach the shards' port: a shard answers GetMotion and ListMotions for
# its whole index, so nothing else in the cluster should be able to ask (mutual TLS refuses them
# too; this keeps them from even connecting). Probes are exec probes inside the pod and need no
# rule. Needs a network plugin that enforces NetworkPolicy (Calico, Cilium, ...).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: motionsearch-shard
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: shard
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: shard
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: motionsearch
              app.kubernetes.io/component: coordinator
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: motionsearch
              app.kubernetes.io/component: writer
      ports:
        - protocol: TCP
          port: 50051
    # Prometheus scrapes /metrics (docs/observability.md); narrow `from` to your monitoring
    # namespace where it has one.
    - ports:
        - protocol: TCP
          port: 9090
---
# The coordinators take calls on their gRPC port (TLS and a bearer token; docs/security.md) and
# scrapes on their metrics port.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: motionsearch-coordinator
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: coordinator
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: coordinator
  policyTypes: ["Ingress"]
  ingress:
    - ports:
        - protocol: TCP
          port: 50051
        - protocol: TCP
          port: 9090
---
# The writer takes AddMotions and RemoveMotions (and searches) on its gRPC port, with TLS and a
# bearer token like the coordinators; scrapes on its metrics port.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: motionsearch-writer
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: writer
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: writer
  policyTypes: ["Ingress"]
  ingress:
    - ports:
        - protocol: TCP
          port: 50051
        - protocol: TCP
          port: 9090
