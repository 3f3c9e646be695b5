# Headless Service of the shard StatefulSet: gives every shard pod the stable DNS name
# motionsearch-shard-K.motionsearch-shard that the coordinators' topology.txt lists. The
# coordinators check each replica themselves (motionsearch status), so the names are published
# before a pod is ready: a starting pod is found as soon as it listens.
apiVersion: v1
kind: Service
metadata:
  name: motionsearch-shard
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: shard
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: shard
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
