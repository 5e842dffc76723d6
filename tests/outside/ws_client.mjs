// A live-view client on the npm @foxglove/ws-protocol client (over `ws`): connects to a
// world server's `--live` address, subscribes to every advertised topic, decodes each message
// with the schema the server advertised (protobuf FileDescriptorSet, via protobufjs; or
// JSON) and prints one JSON report on stdout when the server closes the connection.
//
// usage: node ws_client.mjs URL MODE TIMEOUT_S
//   MODE all:    read until the server closes (or TIMEOUT_S)
//   MODE static: stop once /world/static and one /tf arrived (a client that joins mid-run)
//   MODE final:  stop once every topic of FINAL_TOPICS arrived (a client that joins a
//                finished run held by --live-hold: it gets each topic's last message)
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const { FoxgloveClient } = wsProtocol;

const [url, mode = "all", timeoutS = "60"] = process.argv.slice(2);
const FINAL_TOPICS = [
  "/world/static",
  "/tf",
  "/robots/markers",
  "/robots/sensing",
  "/robots/trails",
  "/robots/state",
  "/metrics",
];
const report = {
  url,
  mode,
  topics: [],
  counts: {},
  decoded: {},
  decode_errors: [],
  tf_children: [],
  marker_ids: [],
  world_static: { count: 0, entities: 0 },
  state_robots: 0,
  first_tf_sim_s: null,
  last_tf_sim_s: null,
  closed_by: null,
};
const tfChildren = new Set();
const markerIds = new Set();
const decoders = new Map(); // subscription id -> { topic, decode }
const TIME_BASE_S = 946684800; // the recorder's time base: 2000-01-01T00:00:00Z

function protobufDecoder(channel) {
  const bytes = Buffer.from(channel.schema, "base64");
  const set = descriptor.FileDescriptorSet.decode(bytes);
  const root = protobuf.Root.fromDescriptor(set);
  const type = root.lookupType(channel.schemaName);
  return (data) => type.toObject(type.decode(data), { longs: Number, defaults: true });
}

function decoderFor(channel) {
  if (channel.encoding === "protobuf" && channel.schemaEncoding === "protobuf") {
    return protobufDecoder(channel);
  }
  if (channel.encoding === "json") {
    const text = new TextDecoder();
    return (data) => JSON.parse(text.decode(data));
  }
  throw new Error(`${channel.topic}: no decoder for ${channel.encoding}/${channel.schemaEncoding}`);
}

function note(topic, msg) {
  report.decoded[topic] = (report.decoded[topic] ?? 0) + 1;
  if (topic === "/tf") {
    for (const t of msg.transforms) tfChildren.add(t.child_frame_id ?? t.childFrameId);
    const ts = msg.transforms[0]?.timestamp;
    if (ts) {
      const s = Number(ts.seconds ?? ts.sec) - TIME_BASE_S + Number(ts.nanos ?? ts.nsec) * 1e-9;
      report.first_tf_sim_s ??= s;
      report.last_tf_sim_s = s;
    }
  } else if (topic === "/robots/markers") {
    for (const e of msg.entities) markerIds.add(e.id);
  } else if (topic === "/world/static") {
    report.world_static.count += 1;
    report.world_static.entities = msg.entities.length;
  } else if (topic === "/robots/state") {
    report.state_robots = msg.robots.length;
  }
}

function finish(how) {
  if (report.closed_by) return;
  report.closed_by = how;
  report.tf_children = [...tfChildren].sort();
  report.marker_ids = [...markerIds].sort();
  process.stdout.write(JSON.stringify(report) + "\n");
  process.exit(0);
}

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
client.on("serverInfo", (info) => {
  report.server_name = info.name;
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    report.topics.push({
      topic: ch.topic,
      encoding: ch.encoding,
      schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding,
    });
    try {
      decoders.set(client.subscribe(ch.id), { topic: ch.topic, decode: decoderFor(ch) });
    } catch (e) {
      report.decode_errors.push(String(e));
    }
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const d = decoders.get(subscriptionId);
  if (!d) return;
  report.counts[d.topic] = (report.counts[d.topic] ?? 0) + 1;
  try {
    note(d.topic, d.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength)));
  } catch (e) {
    if (report.decode_errors.length < 5) report.decode_errors.push(`${d.topic}: ${e}`);
  }
  if (mode === "static" && report.world_static.count > 0 && tfChildren.size > 0) {
    finish("client");
  }
  if (mode === "final" && FINAL_TOPICS.every((t) => (report.decoded[t] ?? 0) > 0)) {
    finish("client");
  }
});
client.on("error", (e) => {
  if (report.decode_errors.length < 5) report.decode_errors.push(`connection: ${e?.message ?? e}`);
});
client.on("close", () => finish("server"));
setTimeout(() => finish("timeout"), Number(timeoutS) * 1000);
