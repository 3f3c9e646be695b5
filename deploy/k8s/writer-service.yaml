# Where adds go: motionsearch.v1.MotionSearch's AddMotions and RemoveMotions on
# motionsearch-writer:50051 (docs/repository.md). The writer answers searches too, but clients
# search through motionsearch-coordinator; the writer is one pod.
apiVersion: v1
kind: Service
metadata:
  name: motionsearch-writer
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: writer
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: writer
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
