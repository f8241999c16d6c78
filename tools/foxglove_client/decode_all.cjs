// Foxglove's own client code against aff-sitl's live server (tests/test_live.py).
//
// node decode_all.cjs ws://127.0.0.1:PORT
//
// Connects with @foxglove/ws-protocol's FoxgloveClient, offering both subprotocol names
// (the server accepts foxglove.sdk.v1; the client library still names the older one),
// subscribes to every advertised channel and decodes every message of the ros2msg/cdr
// channels with @foxglove/rosmsg2-serialization, from the schema the server advertised.
// When the server closes the connection it prints one JSON line: {"received": {topic: n},
// "decoded": {topic: n}, "errors": [...], "trailing": {topic: n}} and exits 0.
// CommonJS: the packages' ESM builds import without file extensions, which Node refuses.
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const url = process.argv[2];
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const bySubscription = new Map(); // subscription id -> { topic, reader or null }
const received = {}, decoded = {}, trailing = {};
const errors = [];

client.on("advertise", (channels) => {
  for (const channel of channels) {
    let reader = null;
    if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
      try {
        reader = new MessageReader(parse(channel.schema, { ros2: true }));
      } catch (error) {
        errors.push(`${channel.topic}: schema: ${error.message}`);
      }
    }
    bySubscription.set(client.subscribe(channel.id), { topic: channel.topic, reader });
  }
});

client.on("message", ({ subscriptionId, data }) => {
  const { topic, reader } = bySubscription.get(subscriptionId);
  received[topic] = (received[topic] ?? 0) + 1;
  if (reader === null) return;
  try {
    reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    decoded[topic] = (decoded[topic] ?? 0) + 1;
    if (reader.lastReadHadTrailingBytes()) trailing[topic] = (trailing[topic] ?? 0) + 1;
  } catch (error) {
    if (errors.length < 20) errors.push(`${topic}: ${error.message}`);
  }
});

client.on("error", (error) => errors.push(`connection: ${error?.message ?? error}`));
client.on("close", () => {
  console.log(JSON.stringify({ received, decoded, errors, trailing }));
  process.exit(0);
});
