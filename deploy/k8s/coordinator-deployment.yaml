# The coordinators: encode each query once, fan it out to one replica of every shard listed in
# the topology ConfigMap (topology.txt), and merge the shards' top-N lists. They hold no
# motions, only the pattern library, which they read from the shared index volume (read-only,
# following the newest generation's library), so any number of them can run. They serve reads
# only: AddMotions and RemoveMotions go to motionsearch-writer (writer-deployment.yaml).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: motionsearch-coordinator
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: coordinator
spec:
  replicas: 2
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: motionsearch
        app.kubernetes.io/component: coordinator
      # Scraped by Prometheus' usual kubernetes-pods job (docs/observability.md).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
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
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: motionsearch
                    app.kubernetes.io/component: coordinator
      initContainers:
        # Waits until the writer has seeded the shared index volume (index-sync.sh, reader).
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
        - name: coordinator
          image: motionsearch:latest
          imagePullPolicy: IfNotPresent
          command: ["motionsearch-coordinator"]
          args:
            - --index
            - /index
            - --topology
            - /etc/motionsearch/topology/topology.txt
            - --listen
            - 0.0.0.0:50051
            - --metrics-listen
            - 0.0.0.0:9090
            # Sized to the container's limits below (2 CPUs, 1 GiB; docs/limits.md): one worker per
            # CPU, and requests plus transport buffers well under the memory limit.
            - --workers
            - "2"
            - --max-inflight-mb
            - "512"
            - --transport-memory-mb
            - "128"
            # TLS for clients, bearer tokens, mutual TLS to the shards (docs/security.md). The
            # Secrets come from deploy/k8s/create-secrets.sh; the files are reread when the
            # Secrets change, without a restart.
            - --tls-cert
            - /etc/motionsearch/tls/coordinator.crt
            - --tls-key
            - /etc/motionsearch/tls/coordinator.key
            - --auth-token-file
            - /etc/motionsearch/tokens/tokens
            - --shard-tls-ca
            - /etc/motionsearch/tls/ca.crt
            - --shard-tls-cert
            - /etc/motionsearch/tls/coordinator-client.crt
            - --shard-tls-key
            - /etc/motionsearch/tls/coordinator-client.key
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          # gRPC health (grpc.health.v1, open without a token) over TLS: Kubernetes' native grpc
          # probe speaks plaintext only, so an exec probe runs `motionsearch health` in the pod
          # against its own port (the certificate names 127.0.0.1).
          startupProbe:
            exec:
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt"]
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 30
          readinessProbe:
            exec:
              # Ready while some shard serves (the process itself is "" for liveness).
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt", "--service", "motionsearch.v1.MotionSearch"]
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["motionsearch", "health", "--server", "127.0.0.1:50051",
                        "--tls-ca", "/etc/motionsearch/tls/ca.crt"]
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          lifecycle:
            # Let the Service stop sending new connections before SIGTERM.
            preStop:
              exec:
                command: ["sleep", "5"]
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
            - name: topology
              mountPath: /etc/motionsearch/topology
              readOnly: true
            - name: tls
              mountPath: /etc/motionsearch/tls
              readOnly: true
            - name: tokens
              mountPath: /etc/motionsearch/tokens
              readOnly: true
      volumes:
        - name: index
          persistentVolumeClaim:
            claimName: motionsearch-index
            readOnly: true
        # Mounted whole (no subPath), so that an updated Secret reaches the running pod.
        - name: tls
          secret:
            secretName: motionsearch-coordinator-tls
            defaultMode: 0440
        - name: tokens
          secret:
            secretName: motionsearch-tokens
            defaultMode: 0440
        - name: index-sync
          configMap:
            name: motionsearch-index-sync
        - name: topology
          configMap:
            name: motionsearch-topology
