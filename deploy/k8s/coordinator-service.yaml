# The public endpoint: motionsearch.v1.MotionSearch (plus grpc.health.v1 and reflection) on
# motionsearch-coordinator:50051. A ClusterIP Service balances connections, not calls; a client
# that wants its calls spread over the coordinators uses round_robin over the pods
# (docs/deploy.md).
apiVersion: v1
kind: Service
metadata:
  name: motionsearch-coordinator
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: coordinator
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: coordinator
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
