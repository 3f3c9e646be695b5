# The shards. Pod motionsearch-shard-K serves shard K mod S (--shard-from-hostname, S read from
# the index's newest generation), so with S = 4 and 8 pods, shard s has the replicas s and s + 4.
# Every replica reads the same living index folder on the shared volume (index-pvc.yaml),
# read-only, and refreshes to each new generation the writer commits (--refresh-ms), so the
# replicas of a shard converge without a restart (docs/repository.md).
# The replica count is set in kustomization.yaml (replicas:), and must be S x replicas-per-shard,
# as laid out in topology.txt.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: motionsearch-shard
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: shard
spec:
  serviceName: motionsearch-shard
  replicas: 8
  # Shard pods do not depend on each other: start and replace them all at once.
  podManagementPolicy: Parallel
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: shard
  template:
    metadata:
      labels:
        app.kubernetes.io/name: motionsearch
        app.kubernetes.io/component: shard
      # Scraped by Prometheus' usual kubernetes-pods job (docs/observability.md).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM makes motionsearch-shard finish its calls in flight and exit 0.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      affinity:
        podAntiAffinity:
          # Keep the replicas on different nodes where there are enough.
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: motionsearch
                    app.kubernetes.io/component: shard
      initContainers:
        # Waits until the writer has seeded the shared index volume, and checks this pod against
        # the layout (deploy/k8s/index-sync.sh, reader).
        - name: index-sync
          image: motionsearch:latest
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "/etc/motionsearch/index-sync/index-sync.sh"]
          env:
            - name: MS_INDEX_ROLE
              value: reader
            - name: MS_INDEX_ROOT
              value: /index
            - name: MS_TOPOLOGY
              value: /etc/motionsearch/topology/topology.txt
            - name: MS_POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: 500m
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: index
              mountPath: /index
              readOnly: true
            - name: index-sync
              mountPath: /etc/motionsearch/index-sync
              readOnly: true
            - name: topology
              mountPath: /etc/motionsearch/topology
              readOnly: true
      containers:
        - name: shard
          image: motionsearch:latest
          imagePullPolicy: IfNotPresent
          command: ["motionsearch-shard"]
          args:
            - --index
            - /index
            - --shard-from-hostname
            # A new generation is served within a second of its commit.
            - --refresh-ms
            - "1000"
            - --listen
            - 0.0.0.0:50051
            - --metrics-listen
            - 0.0.0.0:9090
            # The index itself lives in this pod's 1 GiB too (docs/limits.md).
            - --max-inflight-mb
            - "256"
            - --transport-memory-mb
            - "128"
            # Mutual TLS: only a client certificate of the cluster's CA naming the coordinator
            # may call anything but health (docs/security.md); files reread on change.
            - --tls-cert
            - /etc/motionsearch/tls/shard.crt
            - --tls-key
            - /etc/motionsearch/tls/shard.key
            - --tls-client-ca
            - /etc/motionsearch/tls/ca.crt
            - --allowed-client-identity
            - motionsearch-coordinator
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          # gRPC health (grpc.health.v1) over mutual TLS, by an exec probe: Kubernetes' native
          # grpc probe speaks plaintext only. The pod presents its own certificate, which passes
          # the handshake; the identity check lets it reach the health service and nothing else.
          # The startup probe gives a large index time to load before liveness counts.
          startupProbe:
            exec:
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt",
                        "--tls-cert", "/etc/motionsearch/tls/shard.crt", "--tls-key", "/etc/motionsearch/tls/shard.key"]
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt",
                        "--tls-cert", "/etc/motionsearch/tls/shard.crt", "--tls-key", "/etc/motionsearch/tls/shard.key"]
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt",
                        "--tls-cert", "/etc/motionsearch/tls/shard.crt", "--tls-key", "/etc/motionsearch/tls/shard.key"]
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: index
              mountPath: /index
              readOnly: true
            - name: tls
              mountPath: /etc/motionsearch/tls
              readOnly: true
      volumes:
        - name: index
          persistentVolumeClaim:
            claimName: motionsearch-index
            readOnly: true
        # Mounted whole (no subPath), so that an updated Secret reaches the running pod.
        - name: tls
          secret:
            secretName: motionsearch-shard-tls
            defaultMode: 0440
        - name: index-sync
          configMap:
            name: motionsearch-index-sync
        # Read by index-sync.sh only, to check the index and this pod against the layout.
        - name: topology
          configMap:
            name: motionsearch-topology
