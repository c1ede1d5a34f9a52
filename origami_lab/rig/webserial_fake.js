// The fake navigator.serial of origami_lab.rig.webserial_fake (see its docstring).
(() => {
  const RELAY = "__RELAY__", INFO = __INFO__;
  const fake = new EventTarget();
  // The browser remembers a granted port across reloads (as Chrome does per origin).
  const remembered = () => { try { return sessionStorage.getItem("fakeSerialGranted") === "1"; } catch (e) { return false; } };
  const state = {chooser: "pick", granted: __GRANTED__ || remembered(), chunks: 0, log: [], port: null};
  fake.__state = state;
  class FakePort extends EventTarget {
    constructor() { super(); this.readable = null; this.writable = null; this._ws = null; }
    getInfo() { return INFO; }
    async open(opts) {
      if (this.readable) throw new DOMException("The port is already open.", "InvalidStateError");
      const ws = new WebSocket(RELAY + "?baud=" + opts.baudRate);
      ws.binaryType = "arraybuffer";
      const answer = await new Promise((ok) => {
        ws.onmessage = (ev) => ok(JSON.parse(ev.data));
        ws.onerror = () => ok({error: "relay"});
      });
      if (answer.error) { ws.close(); throw new DOMException("Failed to open serial port.", "NetworkError"); }
      this._ws = ws;
      const port = this;
      this.readable = new ReadableStream({
        start(c) {
          ws.onmessage = (ev) => {
            if (typeof ev.data === "string") {
              const m = JSON.parse(ev.data);
              if (m.unplug) {
                c.error(new DOMException("The device has been lost.", "NetworkError"));
                port.readable = port.writable = null;
                const e = new Event("disconnect"); e.port = port;
                fake.dispatchEvent(e);
              }
              return;
            }
            state.chunks += 1;
            if (state.log.length < 400000) state.log.push(performance.timeOrigin + performance.now());
            c.enqueue(new Uint8Array(ev.data));
          };
          ws.onclose = () => { try { c.close(); } catch (e) {} };
        },
      });
      this.writable = new WritableStream({
        write(chunk) {
          if (ws.readyState !== WebSocket.OPEN) throw new DOMException("The device has been lost.", "NetworkError");
          ws.send(chunk);
        },
      });
    }
    async setSignals(sig) {
      if (!this._ws) throw new DOMException("The port is closed.", "InvalidStateError");
      this._ws.send(JSON.stringify({signals: sig}));
    }
    async close() {
      if (this._ws) this._ws.close();
      this._ws = null; this.readable = null; this.writable = null;
    }
  }
  const port = new FakePort();
  state.port = port;
  fake.requestPort = async (options) => {
    state.lastFilters = options && options.filters;
    if (state.chooser === "cancel") throw new DOMException("No port selected by the user.", "NotFoundError");
    state.granted = true;
    try { sessionStorage.setItem("fakeSerialGranted", "1"); } catch (e) { /* opaque origin */ }
    return port;
  };
  fake.getPorts = async () => (state.granted ? [port] : []);
  Object.defineProperty(Navigator.prototype, "serial", {get: () => fake, configurable: true});
  window.__fakeSerial = state;
})();
