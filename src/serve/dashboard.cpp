// The dashboard of `debunch serve`: one page served from the binary, no files
// and no CDN. It polls GET /v1/lines, .../events?since=N and .../state once a second and
// draws the time-space diagram (one trace per bus: visit against time), each bus's
// current headway against H, and the last decisions. Narrow screens stack the panels.
#include <openssl/evp.h>

#include <string_view>

#include "debunch/serve/http.hpp"

namespace debunch {

namespace {
// 'sha256-BASE64' of the text between `open` and `close` in the page (CSP 3 hash source).
std::string inline_hash(const std::string& page, std::string_view open, std::string_view close) {
  const std::size_t a = page.find(open);
  const std::size_t b = a == std::string::npos ? a : page.find(close, a + open.size());
  if (b == std::string::npos) return "'none'";
  const std::string_view text = std::string_view(page).substr(a + open.size(), b - a - open.size());
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned len = 0;
  EVP_Digest(text.data(), text.size(), md, &len, EVP_sha256(), nullptr);
  unsigned char b64[4 * ((EVP_MAX_MD_SIZE + 2) / 3) + 1];
  const int n = EVP_EncodeBlock(b64, md, static_cast<int>(len));
  return "'sha256-" + std::string(reinterpret_cast<const char*>(b64), static_cast<std::size_t>(n)) + "'";
}
}  // namespace

const std::string& dashboard_html() {
  static const std::string page = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>debunch serve</title>
<style>
body{font-family:system-ui,sans-serif;margin:0;padding:8px;background:#fafafa;color:#222}
h1{font-size:1.2em;margin:4px 0}h2{font-size:1em;margin:6px 0}
.grid{display:flex;flex-wrap:wrap;gap:8px}
.panel{background:#fff;border:1px solid #ddd;border-radius:6px;padding:8px;flex:1 1 420px;min-width:0;overflow-x:auto}
.wide{flex-basis:100%}
svg{width:100%;height:auto;display:block}
table{border-collapse:collapse;width:100%;font-size:.85em}
td,th{padding:2px 4px;text-align:right;border-bottom:1px solid #eee}
#status{font-size:.85em;color:#666}
select{font-size:1em}
.trace{fill:none;stroke-width:1.5}
.axis{stroke:#999;stroke-width:1}
text{font-size:11px;fill:#555}
</style></head><body>
<h1>debunch serve <select id="line"></select></h1>
<div id="status">connecting…</div>
<div class="grid">
<div class="panel wide"><h2>Time–space diagram (visit against time, one trace per bus)</h2>
<svg id="ts" viewBox="0 0 800 320" preserveAspectRatio="none"></svg></div>
<div class="panel"><h2>Headways against H</h2><svg id="hw" viewBox="0 0 400 200"></svg>
<table id="buses"><thead><tr><th>bus</th><th>visit</th><th>headway s</th><th>d s</th><th>e s</th></tr></thead><tbody></tbody></table></div>
<div class="panel"><h2>Last decisions</h2>
<table id="decisions"><thead><tr><th>#</th><th>bus</th><th>visit</th><th>time s</th><th>hold s</th><th>signal s</th><th>cruise s</th><th>depart s</th></tr></thead><tbody></tbody></table></div>
</div>
<script>
"use strict";
const NS="http://www.w3.org/2000/svg";
let line=null,info=null,next=0,events=[],traces={};
function color(i,n){return "hsl("+Math.round(360*i/Math.max(1,n))+",70%,40%)";}
function el(tag,attrs,parent){const e=document.createElementNS(NS,tag);for(const k in attrs)e.setAttribute(k,attrs[k]);if(parent)parent.appendChild(e);return e;}
function f(x){return x===null||x===undefined?"":Number(x).toFixed(1);}
async function get(url){const r=await fetch(url);if(!r.ok)throw new Error(url+": "+r.status);return r.json();}
function drawTs(){
  const svg=document.getElementById("ts");svg.textContent="";
  if(!events.length)return;
  let t0=Infinity,t1=-Infinity,v1=1;
  for(const e of events){t0=Math.min(t0,e.time);t1=Math.max(t1,e.time);v1=Math.max(v1,e.visit);}
  if(t1<=t0)t1=t0+1;
  const X=t=>40+750*(t-t0)/(t1-t0),Y=v=>300-290*v/v1;
  el("line",{x1:40,y1:300,x2:790,y2:300,class:"axis"},svg);
  el("line",{x1:40,y1:10,x2:40,y2:300,class:"axis"},svg);
  el("text",{x:40,y:315},svg).textContent=Math.round(t0)+" s";
  el("text",{x:740,y:315},svg).textContent=Math.round(t1)+" s";
  el("text",{x:2,y:14},svg).textContent="visit "+v1;
  const by={};
  for(const e of events){(by[e.bus]=by[e.bus]||[]).push(X(e.time).toFixed(1)+","+Y(e.visit).toFixed(1));}
  for(const b in by){
    el("polyline",{points:by[b].join(" "),class:"trace","data-bus":b,stroke:color(+b,info.buses)},svg);
  }
}
function drawState(st){
  const svg=document.getElementById("hw");svg.textContent="";
  const H=st.headway,n=st.buses.length,w=380/Math.max(1,n);
  let hmax=2*H;for(const b of st.buses)if(b.headway)hmax=Math.max(hmax,b.headway);
  const Y=h=>190-180*h/hmax;
  for(const b of st.buses){if(b.visit===null)continue;
    el("rect",{x:10+b.bus*w,y:Y(Math.max(0,b.headway)),width:Math.max(1,w-2),height:190-Y(Math.max(0,b.headway)),fill:color(b.bus,n),class:"bar"},svg);}
  el("line",{x1:10,x2:390,y1:Y(H),y2:Y(H),stroke:"#000","stroke-dasharray":"4 3"},svg);
  el("text",{x:12,y:Y(H)-3},svg).textContent="H = "+H+" s";
  const tb=document.querySelector("#buses tbody");tb.textContent="";
  for(const b of st.buses){if(b.visit===null)continue;const r=tb.insertRow();
    for(const v of [b.bus,b.visit,f(b.headway),f(b.headway_deviation),f(b.schedule_deviation)])r.insertCell().textContent=v;}
}
function drawDecisions(){
  const tb=document.querySelector("#decisions tbody");tb.textContent="";
  for(const e of events.slice(-12).reverse()){const r=tb.insertRow();r.className="decision";
    for(const v of [e.seq,e.bus,e.visit,f(e.time),f(e.hold),f(e.signal),f(e.cruise),f(e.depart_at)])r.insertCell().textContent=v;}
}
async function poll(){
  try{
    for(;;){const page=await get("/v1/lines/"+encodeURIComponent(line)+"/events?since="+next);
      events=events.concat(page.events);next=page.next;if(!page.more)break;}
    const st=await get("/v1/lines/"+encodeURIComponent(line)+"/state");
    drawTs();drawState(st);drawDecisions();
    document.getElementById("status").textContent=info.scenario+" · "+info.controller+" · "+events.length+" events · updated "+new Date().toLocaleTimeString();
  }catch(err){document.getElementById("status").textContent="error: "+err.message;}
  setTimeout(poll,1000);
}
async function start(){
  const lines=(await get("/v1/lines")).lines;const sel=document.getElementById("line");
  for(const l of lines){const o=document.createElement("option");o.value=o.textContent=l.line;sel.appendChild(o);}
  const want=new URLSearchParams(location.search).get("line");
  info=lines.find(l=>l.line===want)||lines[0];line=info.line;sel.value=line;
  sel.onchange=()=>{location.search="?line="+encodeURIComponent(sel.value);};
  poll();
}
start().catch(err=>{document.getElementById("status").textContent="error: "+err.message;});
</script></body></html>
)HTML";
  return page;
}

const std::vector<std::pair<std::string, std::string>>& dashboard_headers() {
  static const std::vector<std::pair<std::string, std::string>> headers = [] {
    const std::string& page = dashboard_html();
    const std::string csp = "default-src 'none'; script-src " + inline_hash(page, "<script>", "</script>") +
                            "; style-src " + inline_hash(page, "<style>", "</style>") +
                            "; connect-src 'self'; img-src 'self'; base-uri 'none'; form-action 'none'; "
                            "frame-ancestors 'none'";
    return std::vector<std::pair<std::string, std::string>>{
        {"Content-Security-Policy", csp}, {"X-Content-Type-Options", "nosniff"}, {"X-Frame-Options", "DENY"}};
  }();
  return headers;
}

}  // namespace debunch
